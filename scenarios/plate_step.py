"""Run the paper's plate_step scene on the CPU backend: `python scenarios/plate_step.py --help`."""
from taichi_dem.studies.scenes import plate_step

if __name__ == "__main__":
    plate_step.main()
