"""Run the paper's ball impact scene (Table 1) on the CPU backend: `python scenarios/ball_impact.py --help`."""
from taichi_dem.studies.scenes import ball_impact

if __name__ == "__main__":
    ball_impact.main()
