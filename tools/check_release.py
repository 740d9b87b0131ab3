"""Release check: build the wheel and sdist, check them, install the wheel into a fresh virtual
environment and run the installed command on a shipped example (``.ci/run`` runs this).

    python tools/check_release.py [--keep DIR]

Fails (exit 1, one line saying what) when:

* ``python -m build`` or ``twine check --strict`` fails;
* the wheel leaves out a module of ``optcoord``, ``verify`` or ``studies``, a shipped problem
  file or ``py.typed``, or ships ``tests``;
* the sdist leaves out the tests, the docs, the changelog or the licence;
* the versions disagree: ``optcoord/_version.py``, the file names, ``optcoord --version``
  of the installed package, and a section of ``CHANGELOG.md``;
* the installed ``optcoord check completeness`` on the shipped ``report_sequence_5.toml``
  does not say HOLDS (run from an empty directory, so that nothing of the source tree is
  imported).

Prints how long each step took.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tarfile
import tempfile
import time
import venv
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("optcoord", "verify", "studies")


class Failed(Exception):
    pass


def _run(cmd: list[str], *, cwd: Path | None = None) -> str:
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        tail = (done.stdout + done.stderr).strip().splitlines()[-15:]
        raise Failed(f"{' '.join(cmd[:4])} ... exited {done.returncode}:\n" + "\n".join(tail))
    return done.stdout


def source_version() -> str:
    text = (ROOT / "optcoord" / "_version.py").read_text()
    found = re.search(r'__version__ = "([^"]+)"', text)
    if found is None:
        raise Failed('optcoord/_version.py: no __version__ = "..."')
    return found.group(1)


def check_wheel(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {
        str(p.relative_to(ROOT))
        for package in PACKAGES
        for p in (ROOT / package).rglob("*")
        if p.suffix in (".py", ".toml", ".typed") and "__pycache__" not in p.parts
    }
    missing = sorted(expected - names)
    if missing:
        raise Failed(f"the wheel leaves out {len(missing)} file(s): {missing[:8]}")
    if any(n.startswith("tests/") for n in names):
        raise Failed("the wheel ships tests/")
    if not any(n.endswith("licenses/LICENSE") for n in names):
        raise Failed("the wheel has no LICENSE")


def check_sdist(sdist: Path) -> None:
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    for required in ("CHANGELOG.md", "LICENSE", "README.md", "pyproject.toml", "docs/conf.py",
                     "tests/test_docs.py", "optcoord/examples/report_sequence_5.toml"):  # fmt: skip
        if required not in names:
            raise Failed(f"the sdist leaves out {required}")
    if any(n.startswith("docs/_build") for n in names):
        raise Failed("the sdist ships a built site (docs/_build)")


def check_installed(wheel: Path, work: Path, version: str) -> None:
    env = work / "venv"
    venv.create(env, with_pip=True)
    python, command = env / "bin" / "python", env / "bin" / "optcoord"
    _run([str(python), "-m", "pip", "install", "-q", str(wheel)])
    empty = work / "elsewhere"
    empty.mkdir()
    shown = _run([str(command), "--version"], cwd=empty).strip()
    if shown.split()[-1] != version:
        raise Failed(f"optcoord --version says {shown!r}, the source says {version}")
    example = _run(
        [str(python), "-c",
         "from optcoord.io.examples import example_path; "
         "print(example_path('report_sequence_5.toml'))"],
        cwd=empty,
    ).strip()  # fmt: skip
    if not example.startswith(str(env)):
        raise Failed(f"the example was found outside the environment: {example}")
    verdict = _run([str(command), "check", "completeness", example], cwd=empty)
    if not verdict.startswith("HOLDS"):
        raise Failed(f"optcoord check completeness {example}: {verdict.strip()}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", help="build into this directory (default: a temporary one)")
    args = parser.parse_args()
    version = source_version()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.keep) if args.keep else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        dist = work / "dist"
        steps = [
            ("build wheel and sdist", lambda: _run(
                [sys.executable, "-m", "build", "--outdir", str(dist), str(ROOT)])),
            ("twine check --strict", lambda: _run(
                [sys.executable, "-m", "twine", "check", "--strict", *map(str, dist.iterdir())])),
            ("wheel contents", lambda: check_wheel(dist / f"optcoord-{version}-py3-none-any.whl")),
            ("sdist contents", lambda: check_sdist(dist / f"optcoord-{version}.tar.gz")),
            ("changelog section", lambda: _changelog(version)),
            ("install into a fresh venv, run optcoord",
             lambda: check_installed(dist / f"optcoord-{version}-py3-none-any.whl", work, version)),
        ]  # fmt: skip
        for name, step in steps:
            start = time.monotonic()
            try:
                step()
            except (Failed, FileNotFoundError) as exc:
                print(f"release check FAILED at {name}: {exc}")
                return 1
            print(f"{name:42s} ok  {time.monotonic() - start:6.1f} s", flush=True)
    print(f"release check passed: optcoord {version}")
    return 0


def _changelog(version: str) -> None:
    text = (ROOT / "CHANGELOG.md").read_text()
    if not re.search(rf"^## \[{re.escape(version)}\]", text, flags=re.MULTILINE):
        raise Failed(f"CHANGELOG.md has no section '## [{version}]'")


if __name__ == "__main__":
    sys.exit(main())
