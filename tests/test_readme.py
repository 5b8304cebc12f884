"""Every command in README.md, run as a new user would run it (issue 7: "the README cannot rot").

The README is *parsed*: every ```sh block (one command a line, `\\` continues), every ```python
block (one script), every named ```yaml block (a file the text says to save), every inline
command of the connect table, and the inline `commands` of the running text (run when cheap;
otherwise the program must run and every --flag shown must be one of its options). Each must
match exactly one rule of RULES below, or `test_every_readme_command_has_exactly_one_rule`
fails: a command added to the README without a rule is caught. Adding one is one line in RULES.

Sections run in README order in one working directory (a temp dir holding symlinks to the
repo's models/, tools/, ground/ and sitl/), as a reader following the README would: the
reference sections use files the walk-through wrote. Nothing is written into the repo.

What the test changes, all visible here:
- Ports: every documented port (14xxx) becomes a free port on 127.0.0.1, the same free port
  for the same documented number; commands that rely on the emulator's default ports get them
  as explicit flags (`--bind/--target`, `--connect`), built from sitl/data/sitl_default.yaml,
  so a README port that disagrees with the real defaults breaks the flow. 0.0.0.0 and
  QGC_HOST become 127.0.0.1 (tests bind loopback only).
- Executables: `.venv/bin/mavquad` and `mavquad` are this interpreter's `mavquad`;
  `.venv/bin/python` and `python` are sys.executable; `make` runs in the repo.
- Small inputs: the per-rule `subs` (shorter flights and durations, smaller benchmarks).
- Long-running commands (`make run`, `mavquad sitl` without --duration, `mavquad record`)
  start, are checked to do their job (a HEARTBEAT on the documented port, a growing log),
  then get SIGINT and must exit 0. Emulators live until the end of their README section or
  the next emulator (one at a time on the documented ports); a recorder until the flight
  after it (or its own check) is over. A named ```yaml block is saved before its section runs.
- External clients (MAVProxy, QGroundControl, MAVSDK) are not installed: the port or
  connection string the README gives them is checked against what the emulator serves, and
  pymavlink connects with the equivalent string and must receive the vehicle's HEARTBEAT.
- Not run: `make test` (this is it; `make -n test` must show pytest from the venv) and
  `pip install` of the bench extra (offline; the extra must list scikit-learn).

Adding a README command = one Rule line: its pattern as written, how to run it (an
emulator: "serve"; a one-shot command: "run"), any small-input `subs`, a `check` of its
result, and `extra={"before": fn}` for an input file the reader would have (e.g. a signing
key for `mavquad sitl --signing-key key.txt`).
"""

from __future__ import annotations

import glob
import json
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest
from pymavlink import mavutil

from sitl.config import load_config

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
BIN = Path(sys.executable).parent
SHARED_DATA = REPO.parent / "shared" / "data"
PX4_CSV = SHARED_DATA / "real" / "px4_s250aq_2016-12-13.csv.gz"
WALL_S = 120.0  # default timeout of one command


# ---------------------------------------------------------------- parsing the README

@dataclass
class Command:
    section: str  # "## A / ### B"
    kind: str  # sh | python | yaml | inline
    text: str
    name: str = ""  # yaml: the file the text says to save it as; inline: the table row's client


def parse_readme(text: str) -> list[Command]:
    cmds: list[Command] = []
    h2 = h3 = ""
    lines = text.splitlines()
    i = 0
    prose: list[str] = []  # text since the last code block (names the next yaml block)
    while i < len(lines):
        line = lines[i]
        fence = re.match(r"^```(\S*)\s*$", line)
        if fence:
            lang = fence.group(1)
            j = i + 1
            while not lines[j].startswith("```"):
                j += 1
            body = lines[i + 1:j]
            section = f"{h2} / {h3}" if h3 else h2
            if lang in ("sh", "shell", "bash"):
                for cmd in _sh_commands(body):
                    cmds.append(Command(section, "sh", cmd))
            elif lang == "python":
                cmds.append(Command(section, "python", "\n".join(body) + "\n"))
            elif lang == "yaml":
                named = re.findall(r"saved as `([^`]+)`", " ".join(prose))
                cmds.append(Command(section, "yaml", "\n".join(body) + "\n", named[-1] if named else ""))
            elif lang != "text":
                cmds.append(Command(section, f"unknown-language:{lang or 'none'}", "\n".join(body)))
            prose = []
            i = j + 1
            continue
        if line.startswith("## "):
            h2, h3 = line[3:].strip(), ""
        elif line.startswith("### "):
            h3 = line[4:].strip()
        elif line.startswith("| ") and h2.startswith("Connect") and not re.match(r"^\|[-| ]+\|$", line):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if cells[0] != "client":
                for code in re.findall(r"`([^`]+)`", cells[1]):
                    cmds.append(Command(h2, "inline", code, cells[0]))
                cmds.append(Command(h2, "row", cells[1], cells[0]))
        prose.append(line)
        i += 1
    return cmds


PROSE_COMMAND = re.compile(r"make \S|mavquad\b|\.venv/bin/|python \S|\. \.venv|--connect \S|tools/\S+\.py ")


def parse_prose(text: str) -> list[Command]:
    """Inline `commands` in the running text (outside code blocks and the connect table)."""
    out, h2, h3 = [], "", ""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    for para in re.split(r"\n\s*\n", text):
        first = para.lstrip().splitlines()[0] if para.strip() else ""
        if first.startswith("## "):
            h2, h3 = first[3:].strip(), ""
        elif first.startswith("### "):
            h3 = first[4:].strip()
        if first.startswith("|"):
            continue
        for code in re.findall(r"`([^`]+)`", " ".join(para.split())):
            if PROSE_COMMAND.match(code):
                out.append(Command(f"{h2} / {h3}" if h3 else h2, "prose", code))
    return out


def _sh_commands(body: list[str]) -> list[str]:
    """One command a line (`\\` continues it), as written, its trailing comment removed."""
    out, cur = [], ""
    for line in body:
        line = _strip_comment(line).strip()
        if line.endswith("\\"):
            cur += line[:-1].strip() + " "
            continue
        cur = (cur + line).strip()
        if cur:
            out.append(re.sub(r"\s+(?=(?:[^']*'[^']*')*[^']*$)", " ", cur))
        cur = ""
    return out


def _strip_comment(line: str) -> str:
    quote = None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i]
    return line


# ---------------------------------------------------------------- running things

def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _restore_sigint() -> None:  # a parent started in the background may have ignored it
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def heartbeat(url: str, sysid: int = 1, wall_s: float = 30.0, autopilot: int | None = None, proc=None):
    """The vehicle's HEARTBEAT over `url` (udpout: we send GCS heartbeats so it learns us)."""
    m = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    try:
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            if proc is not None and not proc.alive():
                raise AssertionError(f"{shlex.join(proc.argv)} exited {proc.popen.returncode}:\n{proc.tail()}")
            if url.startswith("udpout:"):
                m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if hb is not None and hb.get_srcSystem() == sysid and hb.get_srcComponent() == 1:
                if autopilot is not None:
                    assert hb.autopilot == autopilot, hb
                return hb
        raise AssertionError(f"no HEARTBEAT from system {sysid} on {url} within {wall_s} s")
    finally:
        m.close()


@dataclass
class Proc:
    argv: list[str]
    popen: subprocess.Popen
    out: Path  # stdout+stderr file

    def alive(self) -> bool:
        return self.popen.poll() is None

    def interrupt(self, wall_s: float = 20.0) -> int:
        """Ctrl-C: SIGINT to the program (for `make run`, to the emulator make started)."""
        pid = self.popen.pid
        children = Path(f"/proc/{pid}/task/{pid}/children")
        if self.argv[0] == "make" and children.exists() and children.read_text().split():
            pid = int(children.read_text().split()[0])
        if self.alive():
            os.kill(pid, signal.SIGINT)
        try:
            return self.popen.wait(wall_s)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait(5)
            raise AssertionError(f"{shlex.join(self.argv)} did not stop on SIGINT within {wall_s} s")

    def tail(self) -> str:
        return self.out.read_text(errors="replace")[-3000:]


class Session:
    """The reader's working directory, ports and the programs still running."""

    def __init__(self, work: Path):
        self.work = work
        for d in ("models", "tools", "ground", "sitl"):
            (work / d).symlink_to(REPO / d)
        cfg = load_config()
        self.default_bind = cfg.bind.port
        self.default_targets = [t.port for t in cfg.targets]
        self.ports: dict[int, int] = {}
        self.background: list[Proc] = []  # emulators of the current section
        self.recorder: tuple[Proc, Path, Callable | None] | None = None
        self.n = 0
        self._help: dict[str, subprocess.CompletedProcess] = {}
        # BLAS threads as `make` sets them (the tools/ scripts do not go through ground/cli.py)
        self.env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", MPLBACKEND="Agg")
        for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
            self.env.setdefault(k, "1")
        # not the `make test ARGS=...` this may run under: it would leak into `make demo`
        for k in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "MAKEOVERRIDES", "ARGS"):
            self.env.pop(k, None)

    def port(self, documented: int) -> int:
        if documented not in self.ports:
            self.ports[documented] = free_udp_port()
        return self.ports[documented]

    # -- text substitutions
    def localise(self, text: str) -> str:
        text = text.replace("0.0.0.0", "127.0.0.1").replace("QGC_HOST", "127.0.0.1")
        return re.sub(r"\b(14\d\d\d)\b", lambda m: str(self.port(int(m.group(1)))), text)

    def argv(self, cmd: str) -> tuple[list[str], Path]:
        words = shlex.split(self.localise(cmd))
        exe, cwd = words[0], self.work
        if exe in ("mavquad", ".venv/bin/mavquad"):
            tool = BIN / "mavquad"
            head = [str(tool)] if tool.exists() else [sys.executable, "-m", "ground.cli"]
            words = head + words[1:]
            if words[len(head)] == "sitl":
                words += self.default_port_flags(words)
        elif exe in ("python", ".venv/bin/python"):
            words = [sys.executable] + words[1:]
            if any(w.startswith("tools/mission_") for w in words) and "--connect" not in words:
                words += ["--connect", f"udpout:127.0.0.1:{self.port(self.default_bind)}"]
        elif exe == "make":
            cwd = REPO
            if words[1] == "run":
                args = [w for w in words[2:] if w.startswith("ARGS=")]
                given = shlex.split(args[0][5:]) if args else []
                words = words[:2] + ["ARGS=" + shlex.join(given + self.default_port_flags(given))]
        out = []
        for w in words:  # the shell would expand globs
            out += (sorted(glob.glob(w, root_dir=self.work)) or [w]) if "*" in w else [w]
        return out, cwd

    def default_port_flags(self, words: list[str]) -> list[str]:
        flags = []
        if "--bind" not in words:
            flags += ["--bind", f"127.0.0.1:{self.port(self.default_bind)}"]
        if "--target" not in words and "--no-targets" not in words:
            for t in self.default_targets:
                flags += ["--target", f"127.0.0.1:{self.port(t)}"]
        return flags

    # -- processes
    def run(self, cmd: str, timeout: float = WALL_S, shell: bool = False) -> subprocess.CompletedProcess:
        if shell:
            argv, cwd = ["bash", "-c", cmd], self.work
        else:
            argv, cwd = self.argv(cmd)
        r = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=self.env,
                           preexec_fn=_restore_sigint)
        assert r.returncode == 0, f"{shlex.join(argv)} -> {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
        return r

    def help(self, cmd: str) -> subprocess.CompletedProcess:
        """`cmd` (a --help) run once per session: several quoted commands share a program."""
        if cmd not in self._help:
            self._help[cmd] = self.run(cmd)
        return self._help[cmd]

    def start(self, cmd: str) -> Proc:
        argv, cwd = self.argv(cmd)
        self.n += 1
        out = self.work / f".out{self.n}.txt"
        with open(out, "w") as f:
            p = subprocess.Popen(argv, cwd=cwd, stdout=f, stderr=subprocess.STDOUT, env=self.env,
                                 start_new_session=True, preexec_fn=_restore_sigint)
        return Proc(argv, p, out)

    def ensure_vehicle(self) -> None:
        """A command that needs a vehicle and the section started none: the test flies one,
        5x real time, on the default ports (mapped)."""
        if not any(p.alive() for p in self.background):
            proc = self.start("mavquad sitl --speedup 5")
            self.background.append(proc)
            heartbeat(f"udpin:127.0.0.1:{self.port(self.default_targets[0])}", proc=proc)

    def stop_recorder(self) -> None:
        if self.recorder is not None:
            proc, log, check = self.recorder
            self.recorder = None
            rc = proc.interrupt()
            assert rc == 0, proc.tail()
            assert f"{log.name}:" in proc.tail(), proc.tail()  # the summary line at the end
            if check is not None:
                check(self, log)

    def end_section(self) -> None:
        self.stop_recorder()
        self.stop_emulators()

    def stop_emulators(self) -> None:
        procs, self.background = self.background, []
        for p in procs:
            if p.popen.returncode is not None:  # died early: its check failed already
                continue
            rc = p.interrupt()
            assert rc == 0, f"{shlex.join(p.argv)} exited {rc} on SIGINT:\n{p.tail()}"


# ---------------------------------------------------------------- what each command does

@dataclass(frozen=True)
class Rule:
    pattern: str  # regex, matched (fullmatch) against the command as written in the README
    how: str  # see _run_rule: run serve record shell file python client pyexpr qgc row dry help bench_gp
    subs: tuple[tuple[str, str], ...] = ()  # (as written, as run): small inputs
    check: Callable | None = None  # (session, result) -> None: did it do its job?
    vehicle: bool = False  # needs a running emulator (the test starts one if the section has none)
    kinds: tuple[str, ...] = ("sh",)
    extra: dict = field(default_factory=dict)


def _out(r) -> str:
    return r.stdout + r.stderr


def _json_last(r) -> dict:
    return json.loads(r.stdout.strip().splitlines()[-1])


def check_pushed(s: Session, cmd_words: list[str], proc: Proc) -> None:
    """The emulator serves: a HEARTBEAT where it pushes, or (no targets) to a peer that calls."""
    words = []
    for w in cmd_words:  # make run ARGS="..."
        words += shlex.split(w[5:]) if w.startswith("ARGS=") else [w]
    cmd_words = words
    sysid = int(cmd_words[cmd_words.index("--sysid") + 1]) if "--sysid" in cmd_words else 1
    autopilot = mavutil.mavlink.MAV_AUTOPILOT_PX4 if "px4" in cmd_words else mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    if "--no-targets" in cmd_words:
        bind = cmd_words[cmd_words.index("--bind") + 1]
        heartbeat(f"udpout:{bind}", sysid, autopilot=autopilot, proc=proc)
    else:
        target = cmd_words[cmd_words.index("--target") + 1]
        heartbeat(f"udpin:{target}", sysid, autopilot=autopilot, proc=proc)
    assert proc.alive(), proc.tail()


def check_client_url(s: Session, code: str) -> None:
    """An external client's connection string: the port is one the emulator serves, and
    pymavlink with the same string (our side of it) receives the vehicle's HEARTBEAT."""
    m = re.search(r"(udpout|udpin|udp)(?::|://)([\d.]*):(\d+)", code)
    assert m, code
    scheme, port = m.group(1), int(m.group(3))
    if scheme == "udpout":  # the client sends to the emulator
        assert port == s.default_bind, (code, s.default_bind)
        heartbeat(f"udpout:127.0.0.1:{s.port(port)}")
    else:  # the client listens where the emulator pushes
        assert port in s.default_targets, (code, s.default_targets)
        heartbeat(f"udpin:127.0.0.1:{s.port(port)}")


def check_pymavlink_expr(s: Session, code: str) -> None:
    """Evaluate the README's own pymavlink call (ports mapped), introduce ourselves, get a HEARTBEAT."""
    m = eval(s.localise(code), {"mavutil": mavutil})  # noqa: S307 (our own README)
    try:
        end = time.monotonic() + 30
        while time.monotonic() < end:
            m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if hb is not None and hb.get_srcSystem() == 1:
                assert m.source_system == 255
                return
        raise AssertionError(f"no HEARTBEAT through {code}")
    finally:
        m.close()


def check_qgc_row(s: Session, row: str) -> None:
    ports = {int(p) for p in re.findall(r"\bport (\d+)", row)}
    assert ports and ports <= set(s.default_targets), (row, s.default_targets)
    for p in ports:  # QGC listens there: so do we
        heartbeat(f"udpin:127.0.0.1:{s.port(p)}")


def check_make_test(s: Session, r) -> None:
    assert re.search(r"\.venv/bin/python -m pytest", r.stdout), r.stdout


def check_bench_extra(s: Session, r) -> None:
    import tomllib

    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(d.startswith("scikit-learn") for d in extras["bench"]), extras


def check_ident_flight(s: Session, r) -> None:
    assert "disarmed: True" in r.stdout, _out(r)


def check_flight_log(s: Session, log: Path) -> None:
    from ground.readers import read_log

    fl = read_log(log)
    need = ("roll_rad", "roll_ref_rad", "thrust_ref_norm", "z_ned_m", "fz_frd_m_s2")
    assert all(n in fl.series for n in need), sorted(fl.series)
    assert fl.series["z_ned_m"].v.min() < -1.0  # it flew


def check_flight_log_present(s: Session, log: Path) -> None:
    from ground.readers import read_log

    assert "roll_rad" in read_log(log).series


def check_inspect(s: Session, r) -> None:
    assert "roll_ref_rad" in r.stdout and "missing: none" in r.stdout, r.stdout[-2000:]


def check_fit(out: str) -> Callable:
    def check(s: Session, r) -> None:
        from models.loader import load_model

        assert (s.work / out).is_file(), _out(r)[-2000:]
        m = load_model(s.work / out)
        assert 0.1 < m.hover_thrust_norm < 0.9

    return check


def check_validate(plots: str | None) -> Callable:
    def check(s: Session, r) -> None:
        text = r.stdout
        if text.lstrip().startswith("{"):
            rep = json.loads(text)
            assert rep["table1"]["roll"]["pm"]["rmse"] < 0.05, rep["table1"]
        else:
            assert "Table I" in text and "Table II" in text, text[-2000:]
        if plots:
            assert len(list((s.work / plots).glob("*.png"))) >= 4

    return check


def check_discrepancy(s: Session, r) -> None:
    rep = json.loads((s.work / "disc" / "report.json").read_text())
    names = [n["effect"] for n in rep["named"]]
    assert "linear_drag" in names, (rep.get("outcome"), names)  # the drag hidden in my_quad.yaml
    assert (s.work / "disc" / "augmented.yaml").is_file()


def check_lockstep_deterministic(s: Session, r) -> None:
    """--lockstep with a script and a seed: the same tlog byte for byte; the script took off."""
    from ground.readers import read_log

    log = s.work / "run.tlog"
    first = log.read_bytes()
    r2 = subprocess.run([a if a != "run.tlog" else "run2.tlog" for a in r.args], cwd=s.work, capture_output=True,
                        text=True, timeout=WALL_S, env=s.env)
    assert r2.returncode == 0, r2.stderr[-2000:]
    assert (s.work / "run2.tlog").read_bytes() == first
    z = read_log(log).series["z_ned_m"].v
    assert z.min() < -2.5, z.min()  # takeoff.yaml: 3 m


def check_list_params(s: Session, r) -> None:
    assert re.search(r"^SR_ATT_HZ\s+\d", r.stdout, re.M) and "INITIAL_MODE" in r.stdout, r.stdout[:500]


def check_readers_snippet(s: Session, r) -> None:
    m = re.match(r"(\d+) segment\(s\), (\d+) samples", r.stdout)
    assert m and int(m.group(1)) >= 1 and int(m.group(2)) > 500, r.stdout


def check_pymavlink_snippet(s: Session, r) -> None:
    assert r.stdout.split() == ["GUIDED", "disarmed"], r.stdout  # README: boots disarmed in GUIDED


def check_mocap(s: Session, r) -> None:
    head = (s.work / "poses.csv").read_text().splitlines()[0]
    assert "vx_ned_m_s" in head and "roll_rad" in head, head


def check_convert(s: Session, r) -> None:
    lines = (s.work / "flight.csv").read_text().splitlines()
    assert "roll_rad" in lines[0] and len(lines) > 20


def check_batch(out: str, n: int) -> Callable:
    """A batch / campaign run: n rows, all ok, in its table and (with --json) on stdout."""
    def check(s: Session, r) -> None:
        import csv

        with open(s.work / out / "table.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        assert len(rows) == n and all(row["status"] == "ok" for row in rows), (rows, _out(r)[-2000:])
        if r.stdout.lstrip().startswith("{"):  # --json
            assert [t["status"] for t in _json_last(r)["tasks"]] == ["ok"] * n

    return check


def _smaller_campaign(s: Session) -> None:
    """The README's campaign at 1 seed, shorter: 8 lockstep flights instead of 16."""
    p = s.work / "campaign.yaml"
    p.write_text(p.read_text().replace("seeds: [0, 1]", "seeds: [0]").replace("duration_s: 15", "duration_s: 12"))


def check_bench_json(s: Session, r) -> None:
    assert isinstance(_json_last(r), dict)


def check_formation(s: Session, r) -> None:
    fig = _json_last(r)
    assert fig["reached_goal"] and fig["min_separation_m"] >= 1.0 and not fig["obstacle_penetration"], fig
    assert (s.work / "formation" / "trajectories.png").exists()


def check_help(s: Session, r) -> None:
    assert r.stdout.startswith("usage:"), r.stdout[:200]


def check_synopsis(s: Session, program: str | None, code: str) -> None:
    """A command quoted in the text, with placeholders: its program runs (`--help`), and every
    --flag it shows is one of that program's options."""
    words = shlex.split((program + " " if program else "") + code.replace("[", " ").replace("]", " "))
    if words[0] == "make":
        s.run(f"make -n {words[1]}")
        return
    if words[0] == "mavquad":
        sub = [words[1]] if len(words) > 1 and not words[1].startswith("-") and words[1].islower() else []
        r = s.help(shlex.join(["mavquad", *sub, "--help"]))
    elif words[:3] == ["python", "-m", "sitl"]:
        r = s.help("python -m sitl --help")
    else:
        script = next(w for w in words if w.endswith(".py"))
        r = s.help(f"python {script} --help")
    flags = re.findall(r"(?<![\w-])(--[a-z][\w-]*)", code)
    missing = [f for f in flags if not re.search(rf"(?<![\w-]){re.escape(f)}(?![\w-])", r.stdout)]
    assert not missing, (code, missing)


def _arm_ack_unsigned(port: int, wall_s: float = 3.0):
    """Send an unsigned MAVLink 2 arm command; the COMMAND_ACK that comes back, if any."""
    from pymavlink.dialects.v20 import ardupilotmega as v2

    mav, rx = v2.MAVLink(None, 255, 190), v2.MAVLink(None)
    rx.robust_parsing = True
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.3)
    try:
        sock.sendto(mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav), ("127.0.0.1", port))
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            try:
                data = sock.recv(65535)
            except socket.timeout:
                continue
            for m in rx.parse_buffer(data) or []:
                if m.get_type() == "COMMAND_ACK" and m.command == 400:
                    return m
        return None
    finally:
        sock.close()


def check_signing_enforced(s: Session, proc: Proc) -> None:
    """A signed emulator answers HEARTBEATs (check_pushed) but refuses unsigned commands."""
    assert _arm_ack_unsigned(s.port(s.default_bind)) is None, "an unsigned arm command was answered"
    assert "signing on" in proc.tail() and "commands only from sysid 255" in proc.tail(), proc.tail()


def check_mavproxy_key(s: Session, code: str) -> None:
    """MAVProxy's `signing key WORD` = SHA-256(WORD): the key the emulator read from key.txt."""
    import hashlib

    from sitl.signing import load_key

    word = re.search(r"signing key (\S+?)\"", code).group(1)
    assert load_key(s.work / "key.txt") == hashlib.sha256(word.encode("ascii")).digest()


def check_signed_snippet(s: Session, r) -> None:
    assert r.stdout.split() == ["arm", "accepted"], r.stdout + r.stderr[-2000:]


def write_markers(s: Session) -> None:
    """markers.csv for the mocap example (the README's user has their own): 2 s of the
    example layout on a slowly turning, climbing quad, Vicon-style mm columns, one occlusion."""
    import numpy as np

    from ground.mocap import load_layout
    from models import frames

    lay = load_layout(REPO / "ground" / "data" / "mocap_layout_example.yaml")
    rows = ["Frame,Time," + ",".join(f"{n} X,{n} Y,{n} Z" for n in lay.names)]
    for k in range(200):
        t = 0.01 * k
        R = np.array(frames.rot_from_euler(0.1 * np.sin(t), 0.05, 0.3 * t))
        world_ned = (R @ lay.body_frd_m.T).T + np.array([0.2 * t, 0.0, -1.0 - 0.1 * t])
        world_nwu = frames.world_vec_to_ned_array(world_ned, "nwu") * 1000.0
        cells = []
        for j, p in enumerate(world_nwu):
            cells += ["", "", ""] if (k % 50 == 7 and j == 1) else [f"{c:.3f}" for c in p]
        rows.append(f"{k},{t:.2f}," + ",".join(cells))
    (s.work / "markers.csv").write_text("\n".join(rows) + "\n")


MISSION_SECONDS = (("--seconds 20", "--seconds 4"),)

# One line per README command. `subs` are the only edits (beyond ports and executables).
RULES: list[Rule] = [
    # quick start
    Rule(r"make run", "serve"),
    Rule(r"make test", "dry", check=check_make_test),
    # connect
    Rule(r"mavproxy\.py --master=udpout:127\.0\.0\.1:\d+", "client", kinds=("inline",), vehicle=True),
    Rule(r"mavquad sitl --bind 0\.0\.0\.0:\d+ --target QGC_HOST:\d+", "serve", kinds=("inline",),
         extra={"until": "checked"}),
    Rule(r'await drone\.connect\(system_address="udp://:\d+"\)', "client", kinds=("inline",), vehicle=True),
    Rule(r"udpin://0\.0\.0\.0:\d+", "client", kinds=("inline",), vehicle=True),
    Rule(r'mavutil\.mavlink_connection\("udpout:127\.0\.0\.1:\d+", source_system=255\)', "pyexpr",
         kinds=("inline",), vehicle=True),
    Rule(r"udpin:127\.0\.0\.1:\d+", "client", kinds=("inline",), vehicle=True),
    Rule(r"(?s).*UDP port \d+, which QGC listens on.*", "qgc", kinds=("row",), vehicle=True),
    Rule(r"(?s)(?!.*UDP port \d+, which QGC).*", "row", kinds=("row",)),  # rows whose inline codes carry it
    Rule(r"(?s)from pymavlink import mavutil\n.*mode_string_v10.*", "python", kinds=("python",), vehicle=True,
         check=check_pymavlink_snippet),
    Rule(r"\.venv/bin/python tools/mission_box\.py", "run", vehicle=True),
    # walk-through
    Rule(r"cp models/data/physics_default\.yaml my_quad\.yaml", "shell"),
    Rule(r"echo '.*linear_drag.*' >> my_quad\.yaml", "shell"),
    Rule(r"\.venv/bin/mavquad sitl --model my_quad\.yaml --speedup 5", "serve"),
    Rule(r"\.venv/bin/mavquad record --connect udpin:127\.0\.0\.1:\d+ --out (ident|validation)\.tlog", "record",
         check=check_flight_log, extra={"until": "next flight"}),
    Rule(r"\.venv/bin/python tools/mission_identification\.py --seconds 20 --seed \d", "run", subs=MISSION_SECONDS,
         check=check_ident_flight),
    Rule(r"\.venv/bin/mavquad inspect ident\.tlog", "run", check=check_inspect),
    Rule(r"\.venv/bin/mavquad fit ident\.tlog --airborne --out my_model\.yaml", "run",
         check=check_fit("my_model.yaml")),
    Rule(r"\.venv/bin/mavquad validate my_model\.yaml validation\.tlog --airborne --plots plots/", "run",
         check=check_validate("plots")),
    Rule(r"\.venv/bin/mavquad discrepancy --model my_model\.yaml --flight ident\.tlog --holdout validation\.tlog "
         r"--out disc/", "run", check=check_discrepancy),
    Rule(r"\.venv/bin/mavquad sitl --model disc/augmented\.yaml", "serve"),
    # reference: the emulator
    Rule(r"mavquad sitl --model my_model\.yaml", "serve"),
    Rule(r"mavquad sitl --personality px4", "serve"),
    Rule(r"mavquad sitl --speedup 5", "serve"),
    Rule(r"mavquad sitl --lockstep --duration 60 --script takeoff\.yaml --log run\.tlog --seed 1", "run",
         subs=(("--duration 60", "--duration 8"),), check=check_lockstep_deterministic),
    Rule(r"mavquad sitl --sysid 2 --bind 127\.0\.0\.1:\d+ --no-targets", "serve"),
    Rule(r"mavquad sitl --param SR_ATT_HZ=100 --param RC_OVERRIDE_TIME=1 --params-file params\.yaml", "serve"),
    Rule(r"mavquad sitl --list-params", "run", check=check_list_params),
    # reference: signing
    Rule(r'echo "my-secret-passphrase" > key\.txt', "shell"),
    Rule(r"mavquad sitl --signing-key key\.txt --gcs-sysid 255", "serve", extra={"after": check_signing_enforced}),
    Rule(r'mavproxy\.py --master=udpout:127\.0\.0\.1:\d+ --cmd="signing key my-secret-passphrase"', "client",
         check=check_mavproxy_key),
    Rule(r"(?s)import hashlib, os\n.*setup_signing.*", "python", kinds=("python",), check=check_signed_snippet),
    Rule(r"(?s)kind: sitl_script\n.*", "file", kinds=("yaml",)),
    # reference: recording, inspecting, converting, mocap
    Rule(r"mavquad record --connect udpin:127\.0\.0\.1:\d+ --forward udpout:127\.0\.0\.1:\d+ --out flight\.tlog",
         "record", vehicle=True, check=check_flight_log_present, extra={"until": "checked", "forward": True}),
    Rule(r"mavquad inspect flight\.tlog --json", "run", check=lambda s, r: _json_last(r)),
    Rule(r"mavquad convert flight\.tlog --to csv --out flight\.csv --rate 50", "run", check=check_convert),
    Rule(r"(?s)from ground\.readers import read_log\n.*", "python", kinds=("python",), check=check_readers_snippet),
    Rule(r"mavquad mocap markers\.csv --layout ground/data/mocap_layout_example\.yaml --out poses\.csv --smooth",
         "run", check=check_mocap, extra={"before": write_markers}),
    # reference: identification
    Rule(r"python tools/gen_flights\.py flights/ --duration-s 60 --noise mocap --seed 0", "run",
         subs=(("--duration-s 60", "--duration-s 8"),)),
    Rule(r"mavquad fit flights/ident_\*\.npz --out model\.yaml --fly thrust=gp", "run",
         check=check_fit("model.yaml")),
    Rule(r"mavquad validate model\.yaml flights/validation\.npz --json", "run", check=check_validate(None)),
    Rule(r"mavquad fit px4\.csv\.gz --mode MANUAL --airborne --half first --mass-kg 0\.5 --out px4\.yaml", "run",
         subs=(("px4.csv.gz", str(PX4_CSV)),), check=check_fit("px4.yaml"), extra={"needs": PX4_CSV}),
    Rule(r"mavquad validate px4\.yaml px4\.csv\.gz --mode MANUAL --airborne --half second", "run",
         subs=(("px4.csv.gz", str(PX4_CSV)),), check=check_validate(None), extra={"needs": PX4_CSV}),
    # reference: fleet scale (batch, campaign)
    Rule(r"mavquad batch fit 'flights/ident_\*\.npz' --out fleet/ --roll pm --pitch pm --yaw-rate pm --thrust pm",
         "run", subs=(("batch fit", "batch fit --workers 2 --dashboard none"),), check=check_batch("fleet", 4)),
    Rule(r"mavquad batch validate flights/validation\.npz --models 'fleet/models/\*\.yaml' --out fleet_val/ --json",
         "run", subs=(("batch validate", "batch validate --workers 2 --dashboard none"),),
         check=check_batch("fleet_val", 4)),
    Rule(r"(?s)kind: campaign\n.*", "file", kinds=("yaml",)),
    Rule(r"mavquad campaign campaign\.yaml --out camp/ --json", "run",
         subs=(("campaign campaign.yaml", "campaign campaign.yaml --workers 2 --dashboard none"),),
         check=check_batch("camp", 8), extra={"before": lambda s: _smaller_campaign(s)}),
    # benchmarks: smallest options; bench_sitl / bench_discrepancy take ~45 s / ~10 s at their
    # smallest, so only their --help is run here
    Rule(r"\.venv/bin/python tools/bench_plant\.py", "run", subs=(("bench_plant.py", "bench_plant.py --steps 2000 "
                                                                   "--repeats 1"),), check=check_bench_json),
    Rule(r"\.venv/bin/pip install -e '\.\[bench\]' && \.venv/bin/python tools/bench_gp\.py", "bench_gp"),
    Rule(r"\.venv/bin/python tools/bench_sitl\.py", "help"),
    Rule(r"\.venv/bin/python tools/bench_readers\.py", "run", subs=(("bench_readers.py", "bench_readers.py "
                                                                     "--size-mb 1"),), check=check_bench_json),
    Rule(r"\.venv/bin/python tools/bench_smoother\.py", "run", subs=(("bench_smoother.py", "bench_smoother.py "
                                                                      "--seeds 1"),), check=check_bench_json),
    Rule(r"\.venv/bin/python tools/bench_discrepancy\.py", "help"),
    Rule(r"\.venv/bin/python tools/bench_batch\.py", "run", subs=(("bench_batch.py", "bench_batch.py --fits 2 "
                                                                   "--duration-s 6 --gp-n-max 20 --noop 10 --warmup-s 0"),),
         check=check_bench_json),
    Rule(r"\.venv/bin/python tools/bench_swarm\.py", "run", subs=(("bench_swarm.py", "bench_swarm.py --seconds 0.5 "
                                                                  "--counts 1 2 --warmup-s 0"),), check=check_bench_json),
    # swarms and formations
    Rule(r"mavquad sitl --count 3", "serve"),
    Rule(r"mavquad sitl --swarm swarm\.yaml --contact-radius 1\.0", "serve"),
    Rule(r"(?s)kind: sitl_swarm\n.*", "file", kinds=("yaml",)),
    Rule(r"mavquad formation --lockstep --out formation/ --json", "run", subs=(("--out", "--vehicles 2 --out"),),
         check=check_formation),
    Rule(r"mavquad formation --connect udpout:127\.0\.0\.1:\d+ --count 3 --vehicles 3", "synopsis"),
    # inline commands in the running text: run when cheap, else their flags must be the program's
    Rule(r"make demo", "run", kinds=("prose",), check=lambda s, r: "landed" in r.stdout or pytest.fail(r.stdout)),
    Rule(r'make run ARGS="--personality px4"', "serve", kinds=("prose",)),
    Rule(r"(\.venv/bin/)?mavquad( sitl| fit)? --help", "run", kinds=("prose",), check=check_help),
    Rule(r"\. \.venv/bin/activate|\.venv/bin/", "exists", kinds=("prose",)),
    Rule(r"\.venv/bin/pip install pyserial", "exists", kinds=("prose",)),  # not run: offline
    Rule(r"--connect /dev/ttyACM0 --baud 921600", "synopsis", kinds=("prose",), extra={"program": "mavquad record"}),
    Rule(r"(?!.*--help$)(?!make run ARGS)(mavquad|python -m sitl|python tools/\S+\.py|tools/\S+\.py|make run)\b.*",
         "synopsis", kinds=("prose",)),
]


def rules_for(cmd: Command) -> list[Rule]:
    text = cmd.text if cmd.kind in ("python", "yaml") else cmd.text.rstrip("\n")
    return [r for r in RULES if cmd.kind in r.kinds and re.fullmatch(r.pattern, text)]


COMMANDS = parse_readme(README.read_text()) + parse_prose(README.read_text())
SECTIONS = list(dict.fromkeys(c.section for c in COMMANDS if c.kind != "prose"))


def test_every_readme_command_has_exactly_one_rule():
    bad = [(c.section, c.kind, c.text, len(rules_for(c))) for c in COMMANDS if len(rules_for(c)) != 1]
    assert not bad, "README commands without exactly one rule in tests/test_readme.py RULES:\n" + \
        "\n".join(f"  [{s}] ({k}) {t!r}: {n} rules" for s, k, t, n in bad)
    assert all(c.name for c in COMMANDS if c.kind == "yaml"), "a yaml block must say which file it is saved as"
    # and the rules are all used: a command removed from the README takes its rule with it
    used = {id(rules_for(c)[0]) for c in COMMANDS}
    assert not [r.pattern for r in RULES if id(r) not in used], [r.pattern for r in RULES if id(r) not in used]


def test_documented_ports_are_the_emulators_defaults():
    cfg = load_config()
    text = README.read_text()
    m = re.search(r"listens on UDP 127\.0\.0\.1:(\d+) and pushes its telemetry to 127\.0\.0\.1:(\d+)\n?"
                  r"\(ground stations\) and 127\.0\.0\.1:(\d+)", text)
    assert m, "the connect section states the ports"
    assert (cfg.bind.host, cfg.bind.port) == ("127.0.0.1", int(m.group(1)))
    assert [t.port for t in cfg.targets] == [int(m.group(2)), int(m.group(3))]
    assert all(t.host == "127.0.0.1" for t in cfg.targets)
    # the MAVProxy line sends to the vehicle's port; QGC and MAVSDK listen where it pushes
    rows = {c.name: c.text for c in COMMANDS if c.kind == "row"}
    assert f"--master=udpout:127.0.0.1:{cfg.bind.port}" in rows["MAVProxy"]
    assert f"UDP port {cfg.targets[0].port}" in rows["QGroundControl"]
    assert f'"udp://:{cfg.targets[1].port}"' in rows["MAVSDK"]
    assert f'"udpout:127.0.0.1:{cfg.bind.port}"' in rows["pymavlink"]


def test_parser_finds_what_it_must():
    """The parser itself: a new ```sh line or table command shows up (so coverage can fail)."""
    sample = ("## Connect a ground station\n\n| client | how |\n|---|---|\n| Foo | `foo --port 14550` |\n\n"
              "## B\n\n```sh\nmavquad new-thing --x 1   # comment\nmavquad a \\\n    --b 2\n```\n\n"
              "saved as `x.yaml`:\n\n```yaml\nkind: k\n```\n\n```\nbare\n```\n")
    cmds = parse_readme(sample)
    assert [(c.kind, c.text) for c in cmds if c.kind != "row"] == [
        ("inline", "foo --port 14550"), ("sh", "mavquad new-thing --x 1"), ("sh", "mavquad a --b 2"),
        ("yaml", "kind: k\n"), ("unknown-language:none", "bare")]
    assert [c.name for c in cmds if c.kind == "yaml"] == ["x.yaml"]
    assert all(len(rules_for(c)) == 0 for c in cmds if c.kind in ("sh", "yaml", "unknown-language:none"))


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    s = Session(tmp_path_factory.mktemp("readme"))
    yield s
    s.end_section()


def _make_is_built() -> bool:
    r = subprocess.run(["make", "-q", ".venv/.installed"], cwd=REPO, capture_output=True, timeout=30)
    return r.returncode == 0 and (REPO / ".venv" / "bin" / "mavquad").exists()


@pytest.mark.timeout(400)
@pytest.mark.parametrize("section", SECTIONS, ids=[re.sub(r"\W+", "_", x.split(" / ")[-1]).strip("_")[:40]
                                                   for x in SECTIONS])
def test_readme_section(section, session):
    cmds = [c for c in COMMANDS if c.section == section and c.kind != "prose"]
    cmds.sort(key=lambda c: c.kind != "yaml")  # files the section says to save: saved before its commands run
    run_all(session, cmds)


@pytest.mark.timeout(120)
def test_readme_inline_commands(session):
    """The commands quoted in the running text (after the sections, in the same directory)."""
    run_all(session, [c for c in COMMANDS if c.kind == "prose"])


def run_all(session: Session, cmds: list[Command]) -> None:
    skipped = []
    try:
        for c in cmds:
            (rule,) = rules_for(c)
            why = run_one(session, c, rule)
            if why:
                skipped.append(f"{c.text!r}: {why}")
    finally:
        session.end_section()
    if skipped:
        pytest.skip("not run: " + "; ".join(skipped))


def _apply(text: str, subs) -> str:
    for old, new in subs:
        assert old in text, (old, text)
        text = text.replace(old, new)
    return text


def run_one(s: Session, c: Command, rule: Rule) -> str | None:
    """Run one README command by its rule; a reason when it cannot run here."""
    if "needs" in rule.extra and not rule.extra["needs"].exists():
        return f"{rule.extra['needs']} absent (reference data)"
    if c.text.startswith("make") and not _make_is_built():
        return "the repo's .venv is not built by make (run `make test`)"
    if rule.vehicle:
        s.ensure_vehicle()
    if "before" in rule.extra:
        rule.extra["before"](s)
    text = _apply(c.text, rule.subs)
    how = rule.how
    if re.match(r"(\.venv/bin/)?mavquad sitl |make run\b", text):
        s.stop_emulators()  # one emulator at a time on the documented ports, as in one terminal
    t0 = time.monotonic()
    try:
        _run_rule(s, c, rule, text, how)
    finally:
        print(f"[readme] {time.monotonic() - t0:5.1f} s  {text[:100]!r}", file=sys.stderr)
    return None


def _run_rule(s: Session, c: Command, rule: Rule, text: str, how: str) -> None:
    if how == "shell":
        s.run(text, shell=True)
    elif how == "file":
        (s.work / c.name).write_text(text)
    elif how == "dry":
        r = s.run(text.replace("make ", "make -n ", 1))
        rule.check(s, r)
    elif how == "client":
        check_client_url(s, c.text)
        if rule.check is not None:
            rule.check(s, c.text)
    elif how == "pyexpr":
        check_pymavlink_expr(s, c.text)
    elif how == "qgc":
        check_qgc_row(s, c.text)
    elif how == "row":
        pass  # its inline commands are rules of their own
    elif how == "python":
        r = _run_python(s, text)
        rule.check(s, r)
    elif how == "help":
        r = s.run(text + " --help")
        check_help(s, r)
    elif how == "exists":  # a path in the venv, or a program of it (not run: offline)
        name = re.match(r"(?:\. )?\.venv/bin/(\S*)", text).group(1)
        assert (BIN / name).exists(), text
    elif how == "synopsis":
        check_synopsis(s, rule.extra.get("program"), text)
    elif how == "bench_gp":
        pip, bench = text.split(" && ")
        check_bench_extra(s, None)  # pip install of the extra: not run (offline)
        r = s.run(bench + " --quick --no-sklearn", timeout=WALL_S)
        check_bench_json(s, r)
    elif how == "run":
        r = s.run(text)
        if rule.check is not None:
            rule.check(s, r)
        if "mission_" in text and s.recorder is not None:
            s.stop_recorder()
    elif how == "serve":
        proc = s.start(text)
        s.background.append(proc)
        check_pushed(s, proc.argv, proc)
        if "after" in rule.extra:
            rule.extra["after"](s, proc)
        if rule.extra.get("until") == "checked":  # an alternative to the section's emulator
            s.stop_emulators()
    elif how == "record":
        s.stop_recorder()
        if rule.extra.get("forward"):
            fwd = text.split("--forward ")[1].split()[0]
            listener = mavutil.mavlink_connection(s.localise(fwd).replace("udpout:", "udpin:"))
        else:
            listener = None
        proc = s.start(text)
        log = s.work / text.split("--out ")[1].split()[0]
        _wait_growing(proc, log)
        if listener is not None:  # the pass-through reaches the GCS side
            try:
                hb = listener.recv_match(type="HEARTBEAT", blocking=True, timeout=20)
                assert hb is not None and hb.get_srcSystem() == 1, "nothing forwarded"
            finally:
                listener.close()
        s.recorder = (proc, log, rule.check)
        if rule.extra.get("until") == "checked":
            s.stop_recorder()
    else:
        raise AssertionError(f"unknown rule kind {how}")


def _run_python(s: Session, code: str) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, "-c", s.localise(code)], cwd=s.work, capture_output=True, text=True,
                       timeout=WALL_S, env=s.env, preexec_fn=_restore_sigint)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def _wait_growing(proc: Proc, log: Path, wall_s: float = 30.0) -> None:
    end, sizes = time.monotonic() + wall_s, []
    while time.monotonic() < end:
        assert proc.alive(), proc.tail()
        sizes.append(log.stat().st_size if log.exists() else 0)
        if len(sizes) >= 3 and 0 < sizes[-3] < sizes[-2] < sizes[-1]:
            return
        time.sleep(0.3)
    raise AssertionError(f"{log} is not growing: {sizes[-5:]}\n{proc.tail()}")
