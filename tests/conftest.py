import pathlib
import signal
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

EXPERIMENTS = ROOT / "experiments"

# Ctrl-C is Python's KeyboardInterrupt in these tests, also where the suite was started with SIGINT
# ignored (a background job of a non-interactive shell inherits SIG_IGN, and Python keeps it)
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _run(spec_path, out, controller=None):
    from smctl.sim import loop as runner
    from smctl.experiment import prepare

    spec, text, res = prepare(spec_path, controller)
    out.mkdir(parents=True, exist_ok=True)
    result = runner.run(res, out / "run.mcap", text, progress=False)
    assert result.status == "ok", result.message
    return out


@pytest.fixture(scope="session")
def small_run(tmp_path_factory):
    """A real run of experiments/fig1c_eq42.yaml (firmware drives, 0.5 s, 500 ticks): its directory."""
    return _run(EXPERIMENTS / "fig1c_eq42.yaml", tmp_path_factory.mktemp("fixed_run"))


@pytest.fixture(scope="session")
def float_run(tmp_path_factory):
    """The same spec with the float law driving the plant (``--controller float``): its directory."""
    return _run(EXPERIMENTS / "fig1c_eq42.yaml", tmp_path_factory.mktemp("float_run"), "float")
