"""The ballistic limit study of the Table 1 plate: v_bl per modelling option by batched bisection
(Recht-Ipson fit of the residual speeds), then V50 with its 95 % interval from runs whose impact
point (within one cell of the centre), yield stress (cov 5 %) and fracture strain (cov 10 %) are
randomised. Resumable: rerun with the same --out after an interruption.

    python scenarios/ballistic_study.py                         # the full study (long: hundreds of impacts)
    python scenarios/ballistic_study.py --quick                 # a few minutes: 7 x 7 plate, one option
    python scenarios/ballistic_study.py --executor dask --scheduler tcp://host:8786

Every option of `taichi-dem sweep ballistic-limit` is accepted after these and overrides them.
"""
import sys

from taichi_dem import ballistic

FULL = ["--options", ",".join(ballistic.OPTIONS), "--grid", "21", "--tol", "2", "--runs", "60",
        "--scatter", "offset=cell,yield=0.05,fracture=0.1", "--out", "outputs/ballistic_study"]
QUICK = ["--options", "joint/hertz", "--grid", "7", "--speeds", "50", "800", "--tol", "25", "--per-round", "3",
         "--runs", "9", "--scatter", "offset=cell,yield=0.05,fracture=0.1", "--out", "outputs/ballistic_study_quick"]


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    quick = "--quick" in argv
    rest = [a for a in argv if a != "--quick"]
    return ballistic.main((QUICK if quick else FULL) + rest)   # later options win (argparse)


if __name__ == "__main__":   # required: Dask worker processes import this script
    main()
