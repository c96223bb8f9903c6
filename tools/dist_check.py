"""What a user of the package gets: build, check the metadata, install, run the demo.

``python tools/dist_check.py`` (or ``make dist-check``) builds the sdist and, from it, the
wheel with ``python -m build`` — so a file missing from the sdist fails here — checks that
both name the MIT licence and ship its text, installs the wheel into a fresh venv (with
the versions of ``constraints.txt``) and runs ``modbot --version`` and ``modbot demo``
from that venv, outside the source tree. Each failure is one line naming what is wrong.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tarfile
import tempfile
import tomllib
import zipfile
from email.parser import Parser
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


class DistCheckFailed(Exception):
    """One thing the built distributions or their installation got wrong."""


def _run(command: list[str], cwd: Path) -> str:
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        tail = (done.stdout + done.stderr).strip().splitlines()[-15:]
        shown = " ".join(command)
        raise DistCheckFailed(f"`{shown}` exited {done.returncode}:\n" + "\n".join(tail))
    return done.stdout


def _check_metadata(text: str, where: str, expected_version: str) -> None:
    metadata = Parser().parsestr(text)
    if metadata.get("License-Expression") != "MIT":
        raise DistCheckFailed(
            f"{where}: License-Expression is {metadata.get('License-Expression')!r}, expected 'MIT'"
        )
    if "LICENSE" not in (metadata.get_all("License-File") or []):
        raise DistCheckFailed(f"{where}: no License-File: LICENSE in the metadata")
    if metadata.get("Version") != expected_version:
        raise DistCheckFailed(
            f"{where}: Version {metadata.get('Version')!r}, expected {expected_version!r} "
            "(pyproject.toml)"
        )


def check_distributions(out: Path, expected_version: str) -> Path:
    """Check the sdist and the wheel in ``out``; return the wheel's path."""
    wheels = sorted(out.glob("modbot-*.whl"))
    sdists = sorted(out.glob("modbot-*.tar.gz"))
    if len(wheels) != 1 or len(sdists) != 1:
        raise DistCheckFailed(f"expected one wheel and one sdist in {out}, found {wheels + sdists}")
    with zipfile.ZipFile(wheels[0]) as wheel:
        names = wheel.namelist()
        info = next((n for n in names if n.endswith(".dist-info/METADATA")), None)
        if info is None:
            raise DistCheckFailed(f"{wheels[0].name}: no METADATA")
        _check_metadata(wheel.read(info).decode(), wheels[0].name, expected_version)
        if not any(n.endswith(".dist-info/licenses/LICENSE") for n in names):
            raise DistCheckFailed(f"{wheels[0].name}: the LICENSE text is not in the wheel")
    with tarfile.open(sdists[0]) as sdist:
        members = sdist.getnames()
        top = members[0].split("/")[0]
        if f"{top}/LICENSE" not in members:
            raise DistCheckFailed(f"{sdists[0].name}: the LICENSE text is not in the sdist")
        pkg_info = sdist.extractfile(f"{top}/PKG-INFO")
        if pkg_info is None:
            raise DistCheckFailed(f"{sdists[0].name}: no PKG-INFO")
        _check_metadata(pkg_info.read().decode(), sdists[0].name, expected_version)
    return wheels[0]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--constraints", type=Path, default=ROOT / "constraints.txt",
                        help="pip constraints for the clean venv (default: constraints.txt)")
    args = parser.parse_args(argv)
    expected = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    constraints = args.constraints.resolve()
    try:
        with tempfile.TemporaryDirectory(prefix="modbot-dist-") as tmp:
            work = Path(tmp)
            out = work / "dist"
            print(f"dist-check: building the sdist and the wheel into {out}", flush=True)
            _run([sys.executable, "-m", "build", "--outdir", str(out), str(ROOT)], cwd=work)
            wheel = check_distributions(out, expected)
            print(f"dist-check: metadata names the licence (MIT, LICENSE), version {expected}")
            venv = work / "venv"
            _run([sys.executable, "-m", "venv", str(venv)], cwd=work)
            pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q",
                   "--disable-pip-version-check"]
            if constraints.exists():
                pip += ["-c", str(constraints)]
            print(f"dist-check: installing {wheel.name} into a clean venv", flush=True)
            _run([*pip, str(wheel)], cwd=work)
            modbot = str(venv / "bin" / "modbot")
            shown = _run([modbot, "--version"], cwd=work).strip()
            if shown != f"modbot {expected}":
                raise DistCheckFailed(
                    f"`modbot --version` says {shown!r}, expected 'modbot {expected}'"
                )
            demo = _run([modbot, "demo"], cwd=work)
            print(demo.rstrip())
            print(f"dist-check: ok — {wheel.name} installs in a clean venv and runs `modbot demo`")
    except DistCheckFailed as error:
        print(f"dist-check: error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
