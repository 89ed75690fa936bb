"""Sweep the ball speed and fit the ballistic limit: `python scenarios/ballistic_limit.py --help`."""
from taichi_dem.studies.scenes import ballistic_limit

if __name__ == "__main__":
    ballistic_limit.main()
