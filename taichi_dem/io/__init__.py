"""What a run writes and reads: results, VTU/PVD frames for ParaView and atomic files (export),
checkpoints (checkpoint).
"""
