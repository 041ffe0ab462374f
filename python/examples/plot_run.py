"""Run a scenario and plot its telemetry with matplotlib (optional dependency:
``pip install matplotlib``).

    python examples/plot_run.py [scenario.toml] [--projected] [--out errors.png]
"""

import argparse
from pathlib import Path

import homography_servo as hs

DEFAULT = Path(__file__).resolve().parents[2] / "scenarios" / "regulation.toml"


def plot(run, out):
    """Translation and rotation errors and the depth estimate against time, into `out`."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise SystemExit(f"plot_run.py needs matplotlib ({e}); pip install matplotlib")
    tel = run.telemetry
    t = tel["t"]
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(7, 7))
    ax[0].semilogy(t, tel["translation_error_mm"])
    ax[0].set_ylabel("translation error (mm)")
    ax[1].semilogy(t, tel["rotation_error_deg"])
    ax[1].set_ylabel("rotation error (deg)")
    ax[2].plot(t, tel["z_hat"], label="estimate")
    ax[2].plot(t, tel["depth_true"], "--", label="true")
    ax[2].set_ylabel("depth z1* (m)")
    ax[2].set_xlabel("t (s)")
    ax[2].legend()
    fig.suptitle(f"{Path(run.summary['scenario']).name}: {run.stop_reason}")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", nargs="?", default=str(DEFAULT))
    p.add_argument("--projected", action="store_true")
    p.add_argument("--out", default="errors.png")
    args = p.parse_args()
    run = hs.run(args.scenario, projected=args.projected)
    print(f"{run.stop_reason}: {run.stop_message}; plot in {plot(run, args.out)}")


if __name__ == "__main__":
    main()
