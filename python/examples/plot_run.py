"""A run's telemetry in matplotlib (an optional dependency: ``pip install matplotlib``).

    python python/examples/plot_run.py [SCENARIO] [--projected] [--out errors.png]

Runs the scenario whole and plots the translation and rotation errors and the depth
estimate ẑ₁* against the true z₁*, from ``Run.telemetry`` (the columns of telemetry.csv).
"""

import sys
from pathlib import Path

import homography_servo as hs

ROOT = Path(__file__).resolve().parents[2]


def plot(run, path):
    """Draw the run's errors and depth estimate into `path` (PNG)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("plot_run.py needs matplotlib: pip install matplotlib")
    tm = run.telemetry
    fig, (ax_err, ax_depth) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    ax_err.semilogy(tm["t"], tm["translation_error_mm"], label="translation (mm)")
    ax_err.semilogy(tm["t"], tm["rotation_error_deg"], label="rotation (deg)")
    ax_err.set_ylabel("error")
    ax_err.legend()
    ax_depth.plot(tm["t"], tm["z_hat"], label="ẑ₁* (estimate)")
    ax_depth.plot(tm["t"], tm["depth_true"], "--", label="z₁* (true)")
    ax_depth.set_xlabel("t (s)")
    ax_depth.set_ylabel("depth (m)")
    ax_depth.legend()
    fig.suptitle(f"{run.stop_reason}, converged: {run.converged}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    print(f"wrote {path}")


def main(argv):
    args = [a for a in argv if not a.startswith("--")]
    out = argv[argv.index("--out") + 1] if "--out" in argv else "errors.png"
    args = [a for a in args if a != out]
    scenario = args[0] if args else ROOT / "scenarios" / "regulation.toml"
    run = hs.run(scenario, projected="--projected" in argv)
    plot(run, out)


if __name__ == "__main__":
    main(sys.argv[1:])
