"""Run the paper's cantilever_step scene on the CPU backend: `python scenarios/cantilever_step.py --help`."""
from taichi_dem.studies.scenes import cantilever_step

if __name__ == "__main__":
    cantilever_step.main()
