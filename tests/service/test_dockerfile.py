"""The Dockerfile cannot be built on this machine (a docker client, no engine, no registry for the base
image), so what can be checked without one is checked here: the image gets every package the project
installs (pyproject's package list), and what the image runs (`runpredict serve` on 0.0.0.0 with the
/data volume) is what the settings read."""
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _dockerfile():
    return (ROOT / "Dockerfile").read_text()


def test_the_image_copies_every_installed_package():
    include = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]["include"]
    packages = {p.rstrip("*").rstrip(".") for p in include}
    copied = set()
    for line in _dockerfile().splitlines():
        m = re.match(r"\s*COPY\s+(.+)", line)
        if m:
            *srcs, _dest = m.group(1).split()
            copied.update(s.rstrip("/") for s in srcs)
    assert packages <= copied, f"Dockerfile does not COPY {sorted(packages - copied)}"
    assert {"pyproject.toml", "README.md"} <= copied     # the build needs both (readme in the metadata)


def test_the_image_serves_on_all_interfaces_with_its_data_on_the_volume():
    text = _dockerfile()
    env = dict(re.findall(r"(RUNPREDICT_[A-Z_]+)=(\S+)", text))
    assert env.get("RUNPREDICT_HOST") == "0.0.0.0"
    assert env.get("RUNPREDICT_DATA_DIR") == "/data" and "VOLUME /data" in text
    assert re.search(r'CMD \["runpredict", "serve"\]', text)
    assert env.get("RUNPREDICT_CACHE_DIR", "").startswith("/data/")   # compiled code kept on the volume
    assert re.search(r"apt-get install[^\n]* gcc", text)                # ... and a compiler to make it
    settings = (ROOT / "service" / "settings.py").read_text()
    solver_env = (ROOT / "solver" / "compiled.py").read_text()
    for name in env:   # every variable set is one the service (or the solver's cache) reads
        assert name.removeprefix("RUNPREDICT_").lower() in settings or f'"{name}"' in solver_env, name
