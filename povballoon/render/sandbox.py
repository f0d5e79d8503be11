"""Run POV-Ray so that a scene cannot write outside the output folder.

POV-Ray's scene language can open files (``#fopen F "/any/path" write``) and
its INI options can run shell commands.  POV-Ray 3.7 has its own guard for
both, ``povray.conf`` (``[File I/O Security] restricted`` and ``[Shellout
Security] forbidden``), but the Debian build of 3.7.0.10 does not enforce the
file part: a scene given a ``povray.conf`` that allows writing only in the
output folder still writes ``/root/evil.txt`` (and reads any file).  The shell-out
part is enforced.  So povballoon does not rely on it alone:

``wrap(argv, out_dir, env)`` returns the argv and environment to start POV-Ray
with, using the first mechanism that works here:

``landlock``  Linux >= 5.13 (any user, no extra package): this module, run as a
              small launcher (``python -I -S sandbox.py ... -- povray ...``),
              restricts itself with Landlock and then ``exec``\\ s POV-Ray.
              Writes are allowed only beneath ``out_dir`` (and ``/dev/null``);
              reads and execution only beneath the system folders (``/usr``,
              ``/lib*``, ``/bin``, ``/sbin``, ``/etc``, ``/dev``, ``/proc``,
              ``/sys``), POV-Ray's own prefix, ``out_dir`` and the private HOME;
              TCP is refused (Landlock ABI >= 4) and signals / abstract sockets
              cannot reach processes outside (ABI >= 6).  The launcher also asks
              the kernel to kill POV-Ray if povballoon dies (``PR_SET_PDEATHSIG``),
              so a killed render leaves no POV-Ray behind still writing.
``bwrap``     bubblewrap, where Landlock is missing: the whole filesystem
              read-only, ``/tmp``, ``/home``, ``/root``… hidden, ``out_dir``
              writable, no network.
``none``      neither: POV-Ray runs with only the ``povray.conf`` settings below,
              and povballoon warns once on stderr.

Always, whatever the mechanism: a private ``HOME`` holding a ``povray.conf``
that says ``restricted`` / shell-outs ``forbidden`` / read+write only ``.`` (the
output folder, POV-Ray's working directory), and ``POVINI`` pointing at an empty
INI file — otherwise POV-Ray reads ``./povray.ini`` from the output folder, a
file a scene could have written there.

``POVBALLOON_SANDBOX`` chooses: ``auto`` (default: the first that works),
``strict`` (like auto, but refuse to render when no mechanism works),
``landlock`` / ``bwrap`` (that one or an error), ``off`` (no sandbox; the
private HOME and POVINI are still used).  ``POVBALLOON_SANDBOX_READ`` adds
folders POV-Ray may read under Landlock (``:``-separated).

This file must stay importable on its own (stdlib only, no package-relative
imports at module level): the launcher runs it with ``python -I -S``.
"""

from __future__ import annotations

import os
import sys

#: environment variable choosing the mechanism
ENV = "POVBALLOON_SANDBOX"
#: extra folders POV-Ray may read (``:``-separated), e.g. where a POV-Ray wrapper script
#: named by ``POVBALLOON_POVRAY`` keeps the real binary
ENV_READ = "POVBALLOON_SANDBOX_READ"
MODES = ("auto", "strict", "landlock", "bwrap", "off")

#: folders POV-Ray may read and execute from (those that exist)
SYSTEM_READ = ("/usr", "/lib", "/lib32", "/lib64", "/libx32", "/bin", "/sbin", "/etc",
               "/dev", "/proc", "/sys", "/nix/store", "/gnu/store")
#: folders bubblewrap hides behind an empty tmpfs (user data; those that exist)
BWRAP_HIDE = ("/tmp", "/var/tmp", "/home", "/root", "/run", "/mnt", "/media", "/srv")

POVRAY_CONF = """\
; povballoon: POV-Ray's own I/O security for one render (see povballoon/sandbox.py)
[File I/O Security]
restricted
[Shellout Security]
forbidden
[Permitted Paths]
read* = %INSTALLDIR%/include
read+write = .
"""

# --- Landlock (linux/landlock.h) ------------------------------------------------

_SYS_CREATE_RULESET, _SYS_ADD_RULE, _SYS_RESTRICT_SELF = 444, 445, 446   # same on every arch but alpha
_CREATE_RULESET_VERSION = 1
_RULE_PATH_BENEATH = 1
_PR_SET_PDEATHSIG = 1
_PR_SET_NO_NEW_PRIVS = 38

FS_EXECUTE = 1 << 0
FS_WRITE_FILE = 1 << 1
FS_READ_FILE = 1 << 2
FS_READ_DIR = 1 << 3
FS_REMOVE_DIR = 1 << 4
FS_REMOVE_FILE = 1 << 5
FS_MAKE_CHAR = 1 << 6
FS_MAKE_DIR = 1 << 7
FS_MAKE_REG = 1 << 8
FS_MAKE_SOCK = 1 << 9
FS_MAKE_FIFO = 1 << 10
FS_MAKE_BLOCK = 1 << 11
FS_MAKE_SYM = 1 << 12
FS_REFER = 1 << 13          # ABI 2
FS_TRUNCATE = 1 << 14       # ABI 3
FS_IOCTL_DEV = 1 << 15      # ABI 5
NET_BIND_TCP = 1 << 0       # ABI 4
NET_CONNECT_TCP = 1 << 1
SCOPE_ABSTRACT_UNIX_SOCKET = 1 << 0   # ABI 6
SCOPE_SIGNAL = 1 << 1

#: rights that apply to a file (a rule on a file may carry only these)
_FILE_RIGHTS = FS_EXECUTE | FS_WRITE_FILE | FS_READ_FILE | FS_TRUNCATE | FS_IOCTL_DEV
_READ = FS_READ_FILE | FS_READ_DIR
_READ_EXEC = _READ | FS_EXECUTE


def _fs_rights(abi: int) -> int:
    """Every filesystem right the kernel's Landlock ABI knows (all handled = denied unless allowed)."""
    rights = (1 << 13) - 1
    if abi >= 2:
        rights |= FS_REFER
    if abi >= 3:
        rights |= FS_TRUNCATE
    if abi >= 5:
        rights |= FS_IOCTL_DEV
    return rights


def _libc():
    import ctypes
    libc = ctypes.CDLL(None, use_errno=True)
    libc.syscall.restype = ctypes.c_long
    libc.prctl.restype = ctypes.c_int
    return libc


def landlock_abi() -> int:
    """The kernel's Landlock ABI version, 0 when Landlock is unavailable (or not Linux)."""
    if not sys.platform.startswith("linux"):
        return 0
    try:
        import ctypes
        libc = _libc()
        abi = libc.syscall(ctypes.c_long(_SYS_CREATE_RULESET), None, ctypes.c_size_t(0),
                           ctypes.c_uint32(_CREATE_RULESET_VERSION))
    except (OSError, AttributeError):
        return 0
    return int(abi) if abi > 0 else 0


def landlock_restrict(read: list[str], write: list[str], write_files: list[str]) -> int:
    """Restrict this process (and what it executes) for good; return the ABI used.

    read: folders/files readable and executable; write: folders with every right;
    write_files: single files that may be written (``/dev/null``).
    Raises OSError when Landlock refuses.
    """
    import ctypes

    abi = landlock_abi()
    if abi < 1:
        raise OSError("Landlock is not available in this kernel")
    libc = _libc()
    handled = _fs_rights(abi)

    class RulesetAttr(ctypes.Structure):
        _fields_ = [("handled_access_fs", ctypes.c_uint64), ("handled_access_net", ctypes.c_uint64),
                    ("scoped", ctypes.c_uint64)]

    class PathBeneath(ctypes.Structure):
        _pack_ = 1
        _fields_ = [("allowed_access", ctypes.c_uint64), ("parent_fd", ctypes.c_int32)]

    attr = RulesetAttr(handled, 0, 0)
    size = 8
    if abi >= 4:
        attr.handled_access_net = NET_BIND_TCP | NET_CONNECT_TCP
        size = 16
    if abi >= 6:
        attr.scoped = SCOPE_ABSTRACT_UNIX_SOCKET | SCOPE_SIGNAL
        size = 24

    def check(result: int, what: str) -> int:
        if result < 0:
            err = ctypes.get_errno()
            raise OSError(err, f"{what}: {os.strerror(err)}")
        return result

    ruleset = check(libc.syscall(ctypes.c_long(_SYS_CREATE_RULESET), ctypes.byref(attr),
                                 ctypes.c_size_t(size), ctypes.c_uint32(0)), "landlock_create_ruleset")
    try:
        def allow(path: str, rights: int) -> None:
            try:
                fd = os.open(path, os.O_PATH | os.O_CLOEXEC)
            except OSError:
                return                                   # absent: nothing to allow
            try:
                if not os.path.isdir(path):
                    rights &= _FILE_RIGHTS
                rule = PathBeneath(rights & handled, fd)
                check(libc.syscall(ctypes.c_long(_SYS_ADD_RULE), ctypes.c_int(ruleset),
                                   ctypes.c_int(_RULE_PATH_BENEATH), ctypes.byref(rule), ctypes.c_uint32(0)),
                      f"landlock_add_rule({path})")
            finally:
                os.close(fd)

        for path in read:
            allow(path, _READ_EXEC)
        for path in write_files:
            allow(path, FS_READ_FILE | FS_WRITE_FILE | FS_TRUNCATE)
        for path in write:
            allow(path, handled)
        check(libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0), "prctl(PR_SET_NO_NEW_PRIVS)")
        check(libc.syscall(ctypes.c_long(_SYS_RESTRICT_SELF), ctypes.c_int(ruleset), ctypes.c_uint32(0)),
              "landlock_restrict_self")
    finally:
        os.close(ruleset)
    return abi


def _die_with_parent(parent: int) -> None:
    """SIGKILL this process when the thread that started it dies (it execs POV-Ray next)."""
    import signal
    try:
        _libc().prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:                           # the parent died before we asked
        os._exit(137)


def _launch(args: list[str]) -> int:
    """The launcher: ``--read P``… ``--write P``… ``--write-file P``… ``[--strict]``
    ``[--parent PID]`` ``-- argv…``: restrict, then exec argv (never returns on success)."""
    read: list[str] = []
    write: list[str] = []
    write_files: list[str] = []
    strict = False
    parent = None
    i = 0
    while i < len(args) and args[i] != "--":
        flag = args[i]
        if flag == "--strict":
            strict = True
            i += 1
            continue
        value = args[i + 1]
        {"--read": read, "--write": write, "--write-file": write_files}.get(flag, []).append(value)
        if flag == "--parent":
            parent = int(value)
        i += 2
    argv = args[i + 1:]
    if not argv:
        sys.stderr.write("povballoon sandbox: no command\n")
        return 2
    if parent is not None:
        _die_with_parent(parent)
    try:
        landlock_restrict(read, write, write_files)
    except OSError as err:
        if strict:
            sys.stderr.write(f"povballoon sandbox: cannot restrict POV-Ray ({err}); "
                             f"refusing to run it ({ENV}=strict)\n")
            return 126
        sys.stderr.write(f"povballoon: warning: POV-Ray runs without a sandbox ({err})\n")
    try:
        os.execv(argv[0], argv)
    except OSError as err:
        sys.stderr.write(f"povballoon sandbox: cannot run {argv[0]!r}: {err.strerror or err}\n")
        return 127
    return 127  # pragma: no cover


# --- choosing and applying a mechanism (the parent side) -------------------------------

_warned = False
_homes: dict[str, str] = {}
_lock = None


def _locked():
    global _lock
    if _lock is None:
        import threading
        _lock = threading.RLock()
    return _lock


def mode(env: dict[str, str] | None = None) -> str:
    """``POVBALLOON_SANDBOX`` (``auto`` when unset); an unknown value is an error."""
    value = (env if env is not None else os.environ).get(ENV, "").strip().lower() or "auto"
    if value not in MODES:
        from ..errors import RenderError
        raise RenderError(f"{ENV}={value!r} is not a sandbox mode (expected one of: {', '.join(MODES)})")
    return value


def _bwrap() -> str | None:
    import shutil
    exe = shutil.which("bwrap")
    if exe is None:
        return None
    import subprocess
    try:
        ok = subprocess.run([exe, "--ro-bind", "/", "/", "--dev", "/dev", "--unshare-net", "--", "/bin/true"],
                            capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.SubprocessError):
        ok = False
    return exe if ok else None


_available: dict[str, object] = {}


def available(name: str) -> bool:
    """Whether mechanism ``name`` (``landlock`` or ``bwrap``) works here (checked once)."""
    if name not in _available:
        if name == "landlock":
            _available[name] = landlock_abi() >= 1 and os.path.isfile(__file__) and bool(sys.executable)
        else:
            _available[name] = _bwrap()
    return bool(_available[name])


def mechanism(env: dict[str, str] | None = None) -> str:
    """The mechanism :func:`wrap` uses under ``env``: ``landlock``, ``bwrap`` or ``none``."""
    m = mode(env)
    if m == "off":
        return "none"
    candidates = (m,) if m in ("landlock", "bwrap") else ("landlock", "bwrap")
    for name in candidates:
        if available(name):
            return name
    if m != "auto":
        from ..errors import RenderError
        wanted = m if m in ("landlock", "bwrap") else "Landlock or bubblewrap"
        raise RenderError(f"no sandbox for POV-Ray: {wanted} is not available here ({ENV}={m}); "
                          "install bubblewrap, use a kernel with Landlock, or unset " + ENV)
    return "none"


def _warn_once(message: str) -> None:
    global _warned
    if not _warned:
        _warned = True
        sys.stderr.write(f"povballoon: warning: {message}\n")


def private_home(out_dir) -> str:
    """A private HOME for POV-Ray (one per output folder and process): ``povray.conf`` and an
    empty ``povray.ini``, outside the output folder so no scene can change them."""
    key = os.path.abspath(str(out_dir))
    home = _homes.get(key)
    if home is None or not os.path.isdir(home):
        import atexit
        import shutil
        import tempfile
        home = tempfile.mkdtemp(prefix="povballoon-povray-home-")
        conf_dir = os.path.join(home, ".povray", "3.7")
        os.makedirs(conf_dir)
        with open(os.path.join(conf_dir, "povray.conf"), "w", encoding="ascii") as f:
            f.write(POVRAY_CONF)
        with open(os.path.join(home, "povray.ini"), "w", encoding="ascii") as f:
            f.write("; povballoon: every option is on POV-Ray's command line\n")
        os.chmod(home, 0o755)
        atexit.register(shutil.rmtree, home, True)
        _homes[key] = home
    return home


def _prefix_of(exe: str) -> str:
    """The install prefix of the POV-Ray binary (``/usr`` for ``/usr/bin/povray``)."""
    real = os.path.realpath(exe)
    return os.path.dirname(os.path.dirname(real)) or "/"


def wrap(argv: list[str], out_dir, env: dict[str, str] | None = None) -> tuple[list[str], dict[str, str]]:
    """The argv and environment that run ``argv`` (POV-Ray, cwd ``out_dir``) sandboxed.

    Raises :class:`~povballoon.errors.RenderError` only when the user asked for a
    mechanism (``strict``, ``landlock``, ``bwrap``) that is not available.
    """
    with _locked():
        return _wrap(list(argv), out_dir, dict(os.environ if env is None else env))


def _wrap(argv: list[str], out_dir, env: dict[str, str]) -> tuple[list[str], dict[str, str]]:
    out = os.path.realpath(str(out_dir))
    home = private_home(out)
    env["HOME"] = home
    env["POVINI"] = os.path.join(home, "povray.ini")
    env.pop("POVRAY_CONF", None)
    m = mode(env)
    name = mechanism(env)
    exe = argv[0]
    prefix = _prefix_of(exe)
    if name == "landlock":
        extra = [p for p in env.get(ENV_READ, "").split(os.pathsep) if p]
        read = ([p for p in SYSTEM_READ if os.path.exists(p)]
                + [prefix, os.path.dirname(os.path.realpath(exe)), home] + extra)
        launcher = [sys.executable, "-I", "-S", os.path.abspath(__file__)]
        for p in read:
            launcher += ["--read", p]
        launcher += ["--write", out, "--write-file", "/dev/null", "--parent", str(os.getpid())]
        if m != "auto":
            launcher.append("--strict")
        return launcher + ["--", *argv], env
    if name == "bwrap":
        bw = [str(_available["bwrap"]), "--die-with-parent", "--unshare-net", "--unshare-ipc",
              "--ro-bind", "/", "/", "--dev", "/dev", "--proc", "/proc"]
        for p in BWRAP_HIDE:
            if os.path.isdir(p) and not os.path.islink(p):
                bw += ["--tmpfs", p]
        own = prefix if prefix != "/" else os.path.dirname(os.path.realpath(exe))
        bw += ["--ro-bind", own, own, "--ro-bind", home, home, "--bind", out, out, "--chdir", out]
        return bw + ["--", *argv], env
    if m == "auto":
        _warn_once("no sandbox for POV-Ray here (no Landlock in this kernel, no bubblewrap): scenes are "
                   "limited only by POV-Ray's povray.conf, which some builds (Debian's 3.7) do not enforce "
                   f"for file writes; install bubblewrap, or set {ENV}=strict to refuse to render")
    return list(argv), env


if __name__ == "__main__":
    sys.exit(_launch(sys.argv[1:]))
