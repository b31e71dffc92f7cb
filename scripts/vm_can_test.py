#!/usr/bin/env python3
"""Helper of scripts/vm-can-test (read its header first). Standard library only.

Host side:
  vm_can_test.py executables CARGO_JSON     the vcan_* test executables in `cargo test
                                            --no-run --message-format=json` output, "name<TAB>path"
  vm_can_test.py initramfs --modules-dir DIR --busybox FILE --init FILE --out FILE MODULE...
                                            a newc initramfs: busybox, /init, the modules (with
                                            their dependencies, decompressed) and /modules.order
  vm_can_test.py summary OUT_DIR            the guest's results: one line per test run, then
                                            "N passed, M failed"; exit 0 iff M == 0 and N > 0
Guest side (in the chroot, with the venv's python):
  vm_can_test.py guest-run OUT_DIR          runs the tests of OUT_DIR/plan.json, each with its
                                            timeout; output to the console and OUT_DIR/logs/
"""

import json
import lzma
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

# --------------------------------------------------------------------------------------------
# host: the test executables cargo built


def cmd_executables(json_path):
    seen, found = set(), []
    for line in Path(json_path).read_text().splitlines():
        if not line.startswith("{"):
            continue
        msg = json.loads(line)
        if msg.get("reason") != "compiler-artifact" or not msg.get("executable"):
            continue
        target = msg["target"]
        if "test" not in target.get("kind", []) or not msg.get("profile", {}).get("test"):
            continue
        name = target["name"]
        if not name.startswith("vcan_") or msg["executable"] in seen:
            continue
        seen.add(msg["executable"])
        found.append((name, msg["executable"]))
    for name, exe in sorted(found):
        print(f"{name}\t{exe}")


# --------------------------------------------------------------------------------------------
# host: the initramfs


def norm(name):
    return name.replace("-", "_")


def module_name(path):
    base = os.path.basename(path)
    for ext in (".ko.xz", ".ko.zst", ".ko.gz", ".ko"):
        if base.endswith(ext):
            return norm(base[: -len(ext)])
    return norm(base)


class Modules:
    """The kernel's modules and their dependencies: from modules.dep where depmod has run,
    else (a .deb unpacked without its postinst has no modules.dep) from each module's own
    .modinfo `depends=`."""

    def __init__(self, modules_dir):
        self.dir = Path(modules_dir)
        self.path = {}  # name -> path relative to the modules dir
        self.dep = {}  # name -> [names], where modules.dep says
        dep_file = self.dir / "modules.dep"
        if dep_file.exists():
            for line in dep_file.read_text().splitlines():
                if ":" in line:
                    path, deps = line.split(":", 1)
                    self.path[module_name(path)] = path
                    # modules.dep lists the deepest dependency last
                    self.dep[module_name(path)] = [module_name(d) for d in reversed(deps.split())]
        else:
            for f in self.dir.rglob("*.ko*"):
                self.path[module_name(f.name)] = str(f.relative_to(self.dir))

    def depends(self, name):
        if name in self.dep:
            return self.dep[name]
        m = re.search(rb"(?:^|\0)depends=([^\0]*)\0", self.data(name))
        return [norm(d) for d in m.group(1).decode().split(",") if d] if m else []

    def data(self, name):
        return decompress(str(self.dir / self.path[name]))


def read_builtin(modules_dir):
    p = Path(modules_dir) / "modules.builtin"
    if not p.exists():
        return set()
    return {module_name(line.strip()) for line in p.read_text().splitlines() if line.strip()}


def decompress(path):
    data = Path(path).read_bytes()
    if path.endswith(".xz"):
        return lzma.decompress(data)
    if path.endswith(".gz"):
        import gzip

        return gzip.decompress(data)
    if path.endswith(".zst"):
        return subprocess.run(
            ["zstd", "-dc", path], check=True, stdout=subprocess.PIPE
        ).stdout
    return data


class Cpio:
    """A newc ("070701") archive, written without root: device nodes are just entries."""

    def __init__(self):
        self.parts = []
        self.ino = 1

    def add(self, name, mode, data=b"", rdev=(0, 0)):
        name_b = name.encode() + b"\0"
        fields = [
            self.ino, mode, 0, 0, 1, 0, len(data), 0, 0, rdev[0], rdev[1], len(name_b), 0,
        ]
        self.ino += 1
        hdr = b"070701" + b"".join(b"%08X" % f for f in fields)
        self.parts.append(hdr + name_b)
        self.parts.append(b"\0" * ((-len(hdr + name_b)) % 4))
        self.parts.append(data)
        self.parts.append(b"\0" * ((-len(data)) % 4))

    def dir(self, name):
        self.add(name, 0o040755)

    def file(self, name, data, mode=0o644):
        self.add(name, 0o100000 | mode, data)

    def symlink(self, name, target):
        self.add(name, 0o120777, target.encode())

    def chardev(self, name, major, minor, mode=0o600):
        self.add(name, 0o020000 | mode, rdev=(major, minor))

    def bytes(self):
        self.add("TRAILER!!!", 0)
        return b"".join(self.parts)


def cmd_initramfs(argv):
    import argparse

    ap = argparse.ArgumentParser(prog="vm_can_test.py initramfs")
    ap.add_argument("--modules-dir", required=True)
    ap.add_argument("--busybox", required=True)
    ap.add_argument("--init", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("modules", nargs="+")
    a = ap.parse_args(argv)

    mods = Modules(a.modules_dir)
    builtin = read_builtin(a.modules_dir)
    asked = {norm(m) for m in a.modules}
    order, done = [], set()

    def want(name, wanted_by=None):
        if name in done:
            return
        done.add(name)
        if name not in mods.path:
            if name in builtin:
                print(f"vm-can-test: module {name}: built into the kernel", file=sys.stderr)
            else:
                print(
                    f"vm-can-test: module {name}: not in this kernel, skipped", file=sys.stderr
                )
            return
        for d in mods.depends(name):
            want(d, name)
        if name not in asked:
            print(f"vm-can-test: module {name}: added (needed by {wanted_by})", file=sys.stderr)
        order.append(name)

    for m in a.modules:
        want(norm(m))

    c = Cpio()
    for d in ("bin", "dev", "proc", "sys", "tmp", "newroot", "lib", "lib/modules"):
        c.dir(d)
    c.chardev("dev/console", 5, 1)
    c.chardev("dev/null", 1, 3, 0o666)
    c.file("bin/busybox", Path(a.busybox).read_bytes(), 0o755)
    c.symlink("bin/sh", "busybox")
    c.file("init", Path(a.init).read_bytes(), 0o755)
    for name in order:
        c.file(f"lib/modules/{name}.ko", mods.data(name))
    c.file("modules.order", "".join(f"{name}\n" for name in order).encode())
    Path(a.out).write_bytes(c.bytes())
    print(
        f"vm-can-test: initramfs with {len(order)} modules: {' '.join(order)}",
        file=sys.stderr,
    )


# --------------------------------------------------------------------------------------------
# guest: run the tests

RUST_RESULT = re.compile(r"^test result: \w+\. (\d+) passed; (\d+) failed;", re.M)
PYTEST_COUNT = re.compile(r"(\d+) (passed|failed|errors?)\b")


def cmd_guest_run(out_dir):
    out = Path(out_dir)
    plan = json.loads((out / "plan.json").read_text())
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    env = dict(plan["env"])
    # files a test keeps for a look afterwards (`--keep` keeps the run folder)
    artifacts = out / "artifacts"
    artifacts.mkdir(exist_ok=True)
    env["VM_CAN_TEST_ARTIFACTS"] = str(artifacts)
    console = sys.stdout
    console.write(f"vm-can-test: guest ready after {uptime():.1f} s\n")
    results = []
    for i, t in enumerate(plan["tests"], 1):
        log_path = logs / f"{i:03d}-{t['kind']}-{t['name']}.log"
        console.write(f"\n=== [{i}/{len(plan['tests'])}] {t['kind']} {t['name']}\n")
        console.flush()
        start = time.monotonic()
        rc, timed_out = run_one(t["argv"], env, plan["repo"], plan["per_test_timeout_s"], log_path)
        secs = time.monotonic() - start
        note = f"timed out after {plan['per_test_timeout_s']} s" if timed_out else f"exit {rc}"
        console.write(f"=== {t['kind']} {t['name']}: {note}, {secs:.1f} s\n")
        console.flush()
        results.append(
            {**t, "rc": rc, "timed_out": timed_out, "seconds": round(secs, 2),
             "log": log_path.name}
        )
        (out / "results.json").write_text(json.dumps(results, indent=1))
    (out / "done").write_text("done\n")


def uptime():
    try:
        return float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return float("nan")


def run_one(argv, env, cwd, timeout_s, log_path):
    with open(log_path, "wb") as log:
        try:
            p = subprocess.Popen(
                argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT, start_new_session=True,
            )
        except OSError as e:
            msg = f"cannot start {argv[0]}: {e}\n".encode()
            log.write(msg)
            sys.stdout.buffer.write(msg)
            return 127, False

        def pump():
            for line in iter(p.stdout.readline, b""):
                log.write(line)
                sys.stdout.buffer.write(line)
                sys.stdout.buffer.flush()

        reader = threading.Thread(target=pump, daemon=True)
        reader.start()
        timed_out = False
        try:
            rc = p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            timed_out = True
            killpg(p.pid, signal.SIGTERM)
            try:
                rc = p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                killpg(p.pid, signal.SIGKILL)
                rc = p.wait()
        # whatever the test left running in its session (daemons, emulators) goes too
        killpg(p.pid, signal.SIGKILL)
        reader.join(timeout=5)
        return rc, timed_out


def killpg(pgid, sig):
    try:
        os.killpg(pgid, sig)
    except ProcessLookupError:
        pass


# --------------------------------------------------------------------------------------------
# host: the summary


def count(kind, text, rc, timed_out):
    """(passed, failed, why) for one test binary or file: the individual tests from libtest's
    or pytest's summary, plus one failure for a run that timed out, crashed or exited non-zero
    without reporting a failed test."""
    if kind == "rust":
        found = RUST_RESULT.findall(text)
        passed = sum(int(p) for p, _ in found)
        failed = sum(int(f) for _, f in found)
    else:
        tail = [ln for ln in text.splitlines() if re.search(r"\bin [\d.]+s\b", ln)]
        found = PYTEST_COUNT.findall(tail[-1]) if tail else []
        counts = {k: int(n) for n, k in found}
        passed = counts.get("passed", 0)
        failed = counts.get("failed", 0) + counts.get("error", 0) + counts.get("errors", 0)
    if timed_out:
        return passed, failed + 1, "timed out"
    if kind == "python" and rc == 5:
        return passed, failed + 1, "pytest collected no tests"
    if rc != 0 and failed == 0:
        return passed, 1, f"exit {rc}"
    if not found:
        if kind == "python" and rc == 0:  # a plain script: exit 0 is one test passed
            return 1, 0, "no pytest summary, exit 0"
        if rc == 0:
            return passed, 1, "no libtest summary"
    return passed, failed, ""


def cmd_summary(out_dir):
    out = Path(out_dir)
    problems = []
    if not (out / "booted").exists():
        problems.append("the guest did not boot (no marker from its init; see the console above)")
    results = []
    try:
        results = json.loads((out / "results.json").read_text())
    except FileNotFoundError:
        pass
    except ValueError:
        problems.append("the guest's results.json is unreadable (it stopped while writing it)")
    if (out / "booted").exists() and not (out / "done").exists():
        problems.append(
            "the guest did not finish its tests (overall timeout, a crash or a hang; "
            "see the console above)"
        )
    total_p = total_f = 0
    print("\n== vm-can-test results")
    for r in results:
        try:
            text = (out / "logs" / r["log"]).read_text(errors="replace")
        except OSError:
            text = ""
        p, f, why = count(r["kind"], text, r["rc"], r["timed_out"])
        total_p += p
        total_f += f
        status = "ok" if f == 0 else "FAILED"
        extra = f" ({why})" if why else ""
        print(f"{status:6} {r['kind']:6} {r['name']}: {p} passed, {f} failed, "
              f"{r['seconds']:.1f} s{extra}")
        # what a test measured (a line of its own output starting with `report `)
        for line in text.splitlines():
            if line.startswith("report "):
                print(f"       {line}")
    if (out / "plan.json").exists():
        planned = json.loads((out / "plan.json").read_text())["tests"]
        for t in planned[len(results):]:
            print(f"FAILED {t['kind']:6} {t['name']}: did not run")
            total_f += 1
    for p in problems:
        print(f"vm-can-test: {p}")
    if total_p + total_f == 0:
        print("vm-can-test: no test ran (none found, or no binary had an ignored test)")
    if problems or total_p == 0:
        total_f = max(total_f, 1)  # the harness's own failure counts as one
    print(f"{total_p} passed, {total_f} failed")
    return 0 if total_f == 0 and total_p > 0 else 1


def main():
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    cmd, rest = sys.argv[1], sys.argv[2:]
    if cmd == "executables":
        cmd_executables(*rest)
    elif cmd == "initramfs":
        cmd_initramfs(rest)
    elif cmd == "guest-run":
        cmd_guest_run(*rest)
    elif cmd == "summary":
        return cmd_summary(*rest)
    else:
        print(__doc__, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
