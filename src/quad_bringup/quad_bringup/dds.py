"""DDS isolation for runs of the graph: a private domain ID per run, and loopback-only transports.

Two mechanisms, because they solve different problems:

* **Between runs on this host**: every run takes its own ``ROS_DOMAIN_ID``. :func:`allocate_domain_id`
  hands out IDs under an exclusive ``flock`` per ID, so concurrent runs (parallel test processes,
  a sweep next to an interactive session) never share one. Processes in different domains use
  different RTPS ports and never discover each other.
* **Towards the network**: :func:`graph_environment` points Fast DDS at
  ``config/fastdds_localhost.xml``, a profile that replaces the builtin transports with shared memory
  plus UDPv4 whitelisted to 127.0.0.1, and replaces multicast discovery with unicast discovery on
  127.0.0.1.

What was measured (Fast DDS 2.14.5 and rmw_fastrtps_cpp of the Jazzy wheels, ``ss -uapn`` of a node
with one publisher, host with ``lo`` and ``eth0``):

=====================================================  =============================================
environment                                            UDP sockets of the node
=====================================================  =============================================
defaults                                               0.0.0.0: multicast 7400+250d, unicast ports,
                                                       7000; an eth0-address send socket
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``            the same without the multicast socket: still
                                                       0.0.0.0 and the eth0 address
profile + ``LOCALHOST``                                127.0.0.1 listeners, **plus** 0.0.0.0 and eth0
                                                       send sockets: rmw_fastrtps appends its own
                                                       UDPv4 transport (no whitelist) in LOCALHOST
                                                       mode, whatever the profile says
profile + ``SYSTEM_DEFAULT`` (what we use)             127.0.0.1 only: unicast discovery and user
                                                       ports, 7000/7001, one send socket
=====================================================  =============================================

So the default environment uses ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT`` (rmw_fastrtps then
leaves the participant QoS of the profile untouched) rather than ``LOCALHOST``: that is the only
combination in which nothing binds a non-loopback address. Discovery between two such processes takes
about 20-60 ms on an idle machine (seconds under heavy load). A process of the same domain on the same
host that runs with plain ``LOCALHOST`` or with no settings at all still interoperates (measured both
ways): our participants announce themselves to 127.0.0.1, where every Fast DDS participant listens.

The profile also shortens the reliable writers' heartbeat period from Fast DDS's 3 s to 100 ms: a
writer learns that its data arrived (``Publisher.wait_for_all_acked``) or that a sample must be resent
only at heartbeats, and measured acknowledgement waits were 1.5-3 s per call with the default.

What the profile does **not** do:

* no authentication or encryption: these wheels' Fast DDS is built without DDS-Security, so any local
  user who joins the domain can read and publish. Isolation from other local users is by domain ID
  only, which is a convention, not a protection;
* the shared-memory transport uses files in ``/dev/shm`` (``fastrtps_*``); processes that die without
  closing their participant leave segments behind (observed: about 100 files, 11 MB, after an
  afternoon of test runs on this machine), which nothing here cleans up;
* it only applies to processes that get this environment; ``ROS_LOCALHOST_ONLY=1`` inherited from a
  shell would switch rmw_fastrtps back to its LOCALHOST behaviour, so it is blanked here, as are
  static peers, discovery-server variables and Fast DDS's working-directory default XML file.

``network=True`` gives the opposite: Fast DDS's defaults (multicast discovery on the subnet), for a
run that must reach another machine (hardware in the loop).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import random
import re
import secrets
import socket
import stat
import sys
import time
from pathlib import Path

from quad_common.errors import LaunchError

PROFILE_NAME = "fastdds_localhost.xml"
#: A run's own profile (the loopback profile, or Fast DDS's defaults with --network, plus the run's
#: partition), written into its run directory.
RUN_PROFILE_NAME = "fastdds.xml"
#: The profile tools join a running graph with (quad param --run, quad faults inject/burst): the run's, over
#: UDP only. A tool is an ordinary process (SCHED_OTHER) and the graph may run at real-time priority
#: (quad run --priority): over shared memory the graph's writers push into the tool's ports and the tool
#: into theirs, under locks that both sides share, and a tool preempted there held up a real-time process
#: (measured: a tool that only connected ended 2 of 5 real-time runs in node_lost, docs/faults.md).
TOOL_PROFILE_NAME = "fastdds-tools.xml"
LOCK_DIR_ENV = "QUAD_DDS_LOCK_DIR"
DEFAULT_LOCK_DIR = "/tmp/quad-dds-domains"

# RTPS well-known ports (DDSI-RTPS 9.6.1.1): PB + DG * domain + offsets; PG per participant.
_PB, _DG, _PG, _D0, _D1 = 7400, 250, 2, 0, 10
# The highest domain ID whose ports stay below 65536 (the ROS 2 docs give 0..101 and 215..232 on Linux
# because of the ephemeral port range; we do not police that, callers choose lo/hi).
MAX_DOMAIN_ID = 232


class DomainUnavailable(LaunchError, RuntimeError):
    """No ROS_DOMAIN_ID can be leased: every ID is held (or unusable), or the one asked for is held."""


class DomainLease:
    """An exclusive claim on one ROS_DOMAIN_ID on this host, held until :meth:`release`.

    The claim is an ``flock`` on ``<lock dir>/<id>.lock``. The kernel drops it when the descriptor is
    closed or the holder dies, so a crashed run never leaves a stale claim. The lock files themselves
    are never deleted: unlinking a lock file while another process is about to lock it would let two
    processes hold "the" lock on different inodes.
    """

    def __init__(self, domain_id: int, path: Path, fd: int):
        self.domain_id = domain_id
        self.path = path
        self._fd: int | None = fd

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Give the ID back (idempotent)."""
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)  # closing the only descriptor releases the flock

    def __int__(self) -> int:
        return self.domain_id

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __del__(self) -> None:
        # Best effort only: a lease should be released explicitly or by its context manager.
        try:
            self.release()
        except Exception:
            pass

    def __repr__(self) -> str:
        return f"DomainLease(domain_id={self.domain_id}, held={self.held})"


def _lock_dir() -> Path:
    d = Path(os.environ.get(LOCK_DIR_ENV, DEFAULT_LOCK_DIR))
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise DomainUnavailable(f"cannot use the DDS domain lock directory {d}: {err.strerror} "
                                f"(set {LOCK_DIR_ENV} to another directory)") from None
    try:
        # Shared by every user of the host, like /tmp itself (sticky: users cannot delete others' files).
        os.chmod(d, 0o1777)
    except PermissionError:
        pass  # created by another user who already set the mode
    return d


class _Unusable(Exception):
    """A lock entry that cannot be a lock (a directory, a file nobody may open): the ID is skipped."""


def _try_lock(path: Path, holder: str = "") -> int | None:
    """The locked descriptor of ``path``, None if another process holds it; raises _Unusable for an entry
    that is not a lockable file. ``holder`` (pid and purpose) is written into it for error messages."""
    writable = True
    try:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except PermissionError:
            fd, writable = os.open(path, os.O_RDONLY | os.O_CLOEXEC), False  # flock works read-only too
    except OSError as err:
        raise _Unusable(f"{path}: {err.strerror}") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):  # e.g. a directory, opened read-only above
        os.close(fd)
        raise _Unusable(f"{path} is not a regular file")
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as e:
        os.close(fd)
        if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            return None
        raise _Unusable(f"{path}: {e.strerror}") from None
    if writable and holder:
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{holder}\n".encode(), 0)
        except OSError:
            pass  # the note is a courtesy; the lock is what counts
    return fd


#: The purpose a graph run leases its domain with (the start of what its lock file says after the pid).
RUN_PURPOSE = "quad run"


def held_by_run(domain_id: int) -> bool:
    """Whether a live ``quad run`` holds the lease of ``domain_id`` (not some other tool)."""
    holder = lease_holder(domain_id)  # "pid N PURPOSE"
    return holder.split(" ", 2)[-1].startswith(RUN_PURPOSE) if holder.startswith("pid ") else False


def lease_holder(domain_id: int) -> str:
    """Who holds the lease of ``domain_id`` (the pid and purpose its holder wrote), '' if unknown."""
    try:
        return (_lock_dir() / f"{domain_id}.lock").read_text().strip()
    except (OSError, UnicodeDecodeError, DomainUnavailable):
        return ""


def domain_ports_busy(domain_id: int, participants: int = 4) -> bool:
    """Whether some DDS participant outside our locking scheme already uses ``domain_id`` here.

    Advisory: tries to bind the domain's multicast discovery port and the unicast discovery ports of
    its first participants on 127.0.0.1. Fast DDS binds those without SO_REUSEADDR on the unicast side
    (and 0.0.0.0 covers 127.0.0.1), so a live participant of another tool in that domain shows up as
    EADDRINUSE. It cannot see participants with higher indices only, nor remote ones.
    """
    base = _PB + _DG * domain_id
    ports = [base + _D0] + [base + _D1 + _PG * i for i in range(participants)]
    for port in ports:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("127.0.0.1", port))
        except OSError as e:
            if e.errno == errno.EADDRINUSE:
                return True
            raise
        finally:
            s.close()
    return False


def allocate_domain_id(lo: int = 1, hi: int = 100, *, skip_busy_ports: bool = True,
                       purpose: str = "") -> DomainLease:
    """Claim a ROS_DOMAIN_ID in ``[lo, hi]`` (inclusive) that no other run on this host holds.

    The search starts at a pseudo-random offset (seeded from the PID and the clock) so that parallel
    test processes mostly try different IDs first instead of all contending for ``lo``. With
    ``skip_busy_ports`` an ID whose discovery ports are already bound (a ROS tool that does not use
    these locks) is skipped too. Domain 0, the ROS default, is outside the default range on purpose.

    Raises:
        DomainUnavailable (a RuntimeError): every ID in the range is taken or unusable; the message says
            how many are held and why the others cannot be used.
    """
    if not (0 <= lo <= hi <= MAX_DOMAIN_ID):
        raise ValueError(f"need 0 <= lo <= hi <= {MAX_DOMAIN_ID}, got lo={lo}, hi={hi}")
    lock_dir = _lock_dir()
    n = hi - lo + 1
    start = random.Random(os.getpid() ^ time.monotonic_ns()).randrange(n)
    held, unusable, busy = 0, [], 0
    for k in range(n):
        domain_id = lo + (start + k) % n
        path = lock_dir / f"{domain_id}.lock"
        try:
            fd = _try_lock(path, f"pid {os.getpid()} {purpose}".strip())
        except _Unusable as err:
            unusable.append(str(err))
            continue
        if fd is None:
            held += 1
            continue
        if skip_busy_ports and domain_ports_busy(domain_id):
            os.close(fd)
            busy += 1
            continue
        clear_stale_shared_memory(domain_id)
        return DomainLease(domain_id, path, fd)
    why = [f"{held} held by other runs"] + ([f"{busy} in use by other DDS programs"] if busy else []) \
        + ([f"{len(unusable)} unusable ({unusable[0]})"] if unusable else [])
    raise DomainUnavailable(f"no free ROS_DOMAIN_ID in [{lo}, {hi}]: {', '.join(why)} (locks in {lock_dir})")


def lease_domain_id(domain_id: int, purpose: str = "") -> DomainLease:
    """Lease exactly ``domain_id`` (a tool that must use a given domain: ``quad replay --domain-id``).

    Raises:
        DomainUnavailable: another run or tool holds it (its holder is named), or its lock entry is unusable.
    """
    if not (0 <= domain_id <= MAX_DOMAIN_ID):
        raise DomainUnavailable(f"ROS_DOMAIN_ID must be in 0..{MAX_DOMAIN_ID}, got {domain_id}")
    path = _lock_dir() / f"{domain_id}.lock"
    try:
        fd = _try_lock(path, f"pid {os.getpid()} {purpose}".strip())
    except _Unusable as err:
        raise DomainUnavailable(f"DDS domain {domain_id} cannot be leased: {err}") from None
    if fd is None:
        holder = lease_holder(domain_id)
        raise DomainUnavailable(f"DDS domain {domain_id} is leased by a running graph or tool"
                                + (f" ({holder})" if holder else "") + "; choose another --domain-id")
    clear_stale_shared_memory(domain_id)
    return DomainLease(domain_id, path, fd)


def fastdds_profile_path() -> Path:
    """The loopback-only Fast DDS profile shipped with quad_bringup (config/, quad_bringup.data_files)."""
    from quad_bringup.data_files import package_data_file

    return package_data_file("config", PROFILE_NAME)


#: Shared memory (/dev/shm) a run needs free before its participants may use the SHM transport: Fast DDS
#: maps a segment per participant (0.5 MiB by default) and dies of SIGBUS when it cannot back one.
SHM_NEEDED_BYTES = 64 << 20
SHM_DIR = "/dev/shm"


#: Fast DDS's shared-memory port files: the port's segment, its lock (a POSIX named semaphore) and its
#: listener lock, named after the port number (which tells the domain: PB + DG * domain + offset).
_SHM_PORT_FILE = re.compile(r"(?:sem\.)?fastrtps_port(\d+)(?:_mutex|_el)?")
_MAPPED_PORT = re.compile(r"fastrtps_port(\d+)")


def clear_stale_shared_memory(domain_id: int, shm_dir: str = SHM_DIR) -> list[str]:
    """Remove ``domain_id``'s Fast DDS shared-memory ports that no live process has mapped; the names removed.

    A port lives in ``fastrtps_port<P>`` with its lock ``sem.fastrtps_port<P>_mutex``; a process killed while
    it held that lock (a SIGKILL in the middle of a push: the fault suite sends hundreds) leaves it held.
    After a day of fault suites here, domain 20's first participant's port lock was held so, among 639 ports
    that dead processes had left behind; a lock made to look so delays the next participant that opens the
    port by 2.1 s (0.5 s to a node's first publish without it, 2.6 s with it: measured), and ``make test``
    failed that day with start-up hangs of 60 and 180 s that it may explain (not shown: the failing runs'
    domains were not kept). Called with the domain's lease held, before anything of ours starts in it: no run
    or tool of ours uses the domain then, and a port that some process maps (a participant outside our
    leases) is left alone, as is any file this user may not remove."""
    lo, hi = _PB + _DG * domain_id, _PB + _DG * (domain_id + 1)
    try:
        names = os.listdir(shm_dir)
    except OSError:
        return []
    ports: dict[int, list[str]] = {}
    for name in names:
        found = _SHM_PORT_FILE.fullmatch(name)
        if found and lo <= int(found.group(1)) < hi:
            ports.setdefault(int(found.group(1)), []).append(name)
    if not ports:
        return []
    mapped = _mapped_shm_ports()
    removed = []
    for port in sorted(set(ports) - mapped):
        for name in ports[port]:
            try:
                os.unlink(os.path.join(shm_dir, name))
            except OSError:
                continue
            removed.append(name)
    return removed


def _mapped_shm_ports() -> set[int]:
    """The Fast DDS port numbers some process on this host has mapped (from every readable /proc/PID/maps)."""
    mapped: set[int] = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/maps") as maps:
                    mapped.update(int(port) for port in _MAPPED_PORT.findall(maps.read()))
            except OSError:
                continue  # gone meanwhile, or another user's (whose files we may not remove anyway)
    return mapped


def shm_free_bytes(path: str = SHM_DIR) -> int | None:
    """Free bytes in ``path`` (None if it cannot be asked)."""
    try:
        st = os.statvfs(path)
    except OSError:
        return None
    return st.f_bavail * st.f_frsize


def new_partition(domain_id: int) -> str:
    """A DDS partition name of the run's own: only participants that use it match the run's endpoints."""
    return f"quad-{int(domain_id)}-{secrets.token_hex(8)}"


def _sender_thread_xml() -> str:
    """The asynchronous sender thread's settings of the loopback profile (config/fastdds_localhost.xml says
    why), for the --network profile too: one place for them."""
    found = re.search(r"<builtin_controllers_sender_thread>.*?</builtin_controllers_sender_thread>",
                      fastdds_profile_path().read_text(), flags=re.S)
    if found is None:
        raise LaunchError(f"{fastdds_profile_path()} has no builtin_controllers_sender_thread settings")
    return re.sub(r"\s+", "", found.group(0))


def run_profile_xml(network: bool = False, partition: str | None = None, shared_memory: bool = True) -> str:
    """The Fast DDS profile of one run: the loopback profile (or, with ``network``, Fast DDS's own
    transports), with every writer and reader in ``partition`` and, without ``shared_memory``, UDP only.

    Why a partition: DDS matches a writer with a reader only when they share a partition, so a program
    that joins the run's domain without the run's profile (another tool, a stray node, ``quad replay``
    into a live run) can see the graph but never deliver a message to it, nor read one (measured: a
    partitioned reader received nothing from a writer of the default partition, and the graph reported
    the writer as ``_NODE_NAME_UNKNOWN_``). The name is not a secret: discovery announces it, so this is
    isolation between cooperating tools, not security (docs/faults.md, "Security")."""
    qos = (f"<qos><partition><names><name>{partition}</name></names></partition></qos>" if partition else "")
    if network:
        transports = ("" if shared_memory else "<userTransports><transport_id>quad_udp</transport_id></userTransports>"
                      "<useBuiltinTransports>false</useBuiltinTransports>")
        participant = ('<participant profile_name="quad_network" is_default_profile="true"><rtps>'
                       f"{transports}{_sender_thread_xml()}</rtps></participant>")
        descriptors = ("" if shared_memory else "<transport_descriptors><transport_descriptor>"
                       "<transport_id>quad_udp</transport_id><type>UDPv4</type></transport_descriptor>"
                       "</transport_descriptors>")
        return ('<?xml version="1.0" encoding="UTF-8" ?>\n'
                '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>'
                f"{descriptors}{participant}"
                f'<data_writer profile_name="quad_writer" is_default_profile="true">{qos}</data_writer>'
                f'<data_reader profile_name="quad_reader" is_default_profile="true">{qos}</data_reader>'
                "</profiles></dds>\n")
    text = fastdds_profile_path().read_text()
    opening = re.search(r'<data_writer profile_name="quad_writer" is_default_profile="true">', text)
    if opening is None:
        raise LaunchError(f"{fastdds_profile_path()} has no default data_writer profile to add the partition to")
    text = text[:opening.end()] + qos + text[opening.end():]
    text = text.replace("</profiles>", f'<data_reader profile_name="quad_reader" is_default_profile="true">{qos}'
                                       "</data_reader>\n  </profiles>")
    if not shared_memory:  # drop the SHM transport from the participant's userTransports
        text = re.sub(r"(<userTransports>.*?)<transport_id>quad_shm</transport_id>\s*", r"\1", text, count=1,
                      flags=re.S)
    return text


def host_profile_xml(address: str, peers: list[str], partition: str | None = None) -> str:
    """The Fast DDS profile of one host of a run split over hosts (quad_bringup.hosts): UDPv4 only, bound to
    ``address`` (the interface whitelist), unicast discovery on it and to every address of ``peers`` (the
    run's hosts, this one included: its other processes), no multicast and no shared memory (which would
    cross the hosts unseen where they share a machine). The writer and reader defaults are the loopback
    profile's (heartbeat period, the run's partition)."""
    # The loopback profile's comments describe loopback; this one is a host's (a comment of its own below).
    text = re.sub(r"\s*<!--.*?-->", "", run_profile_xml(False, partition, shared_memory=False), flags=re.S)
    text = text.replace("<address>127.0.0.1</address>\n        </interfaceWhiteList>",
                        f"<address>{address}</address>\n        </interfaceWhiteList>")
    metatraffic = re.search(r"<metatrafficUnicastLocatorList>.*?</metatrafficUnicastLocatorList>", text, flags=re.S)
    peers_list = re.search(r"<initialPeersList>.*?</initialPeersList>", text, flags=re.S)
    if metatraffic is None or peers_list is None or f"<address>{address}</address>" not in text:
        raise LaunchError(f"{fastdds_profile_path()} lacks the transport, locator or peers list a host profile "
                          "replaces")
    locator = "<locator><udpv4><address>{}</address></udpv4></locator>"
    text = (text[:peers_list.start()] + "<initialPeersList>" + "".join(locator.format(p) for p in peers)
            + "</initialPeersList>" + text[peers_list.end():])
    metatraffic = re.search(r"<metatrafficUnicastLocatorList>.*?</metatrafficUnicastLocatorList>", text, flags=re.S)
    text = (text[:metatraffic.start()] + "<metatrafficUnicastLocatorList>" + locator.format(address)
            + "</metatrafficUnicastLocatorList>" + text[metatraffic.end():])
    note = (f"<!-- One host of a run split over hosts (quad_bringup.hosts): UDPv4 on {address} only, unicast "
            f"discovery to {', '.join(peers)}, no multicast, no shared memory. -->\n")
    return text.replace("<dds ", note + "<dds ", 1)


def graph_environment(domain_id: int, network: bool = False, profile: str | Path | None = None) -> dict[str, str]:
    """Environment variables to overlay on ``os.environ`` for every process of one run.

    Default (``network=False``): loopback-only, see the module docstring for what that means and
    why ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is ``SYSTEM_DEFAULT`` here. Variables that would override
    the isolation if inherited from the user's shell are set to the empty string, which rcl and
    Fast DDS treat exactly like unset.

    ``network=True``: Fast DDS defaults, multicast discovery on the subnet (``SUBNET``), no profile.
    ``profile``: the run's own profile file (:func:`run_profile_xml`, with its partition) instead.
    """
    domain_id = int(domain_id)
    if not (0 <= domain_id <= MAX_DOMAIN_ID):
        raise ValueError(f"ROS_DOMAIN_ID must be in 0..{MAX_DOMAIN_ID}, got {domain_id}")
    env = {
        "ROS_DOMAIN_ID": str(domain_id),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        # Deprecated in Jazzy but still honoured, and it would override the discovery range.
        "ROS_LOCALHOST_ONLY": "",
        "ROS_STATIC_PEERS": "",
        # Fast DDS's own discovery-server switches would replace the simple discovery we configure.
        "ROS_DISCOVERY_SERVER": "",
        "ROS_SUPER_CLIENT": "",
        # Fast DDS also loads ./DEFAULT_FASTRTPS_PROFILES.xml from the working directory unless told not to.
        "SKIP_DEFAULT_XML_FILE": "1",
    }
    if network:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = ""
    else:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(fastdds_profile_path())
    if profile is not None:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(Path(profile).absolute())
    return env


def installed_rmw_implementations() -> list[str]:
    """The RMW implementations installed in this environment (from the ament index, without loading rcl:
    ``import rclpy`` ends the process when RMW_IMPLEMENTATION names a missing one)."""
    prefixes = [Path(sys.prefix)] + [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    found = set()
    for prefix in prefixes:
        index = prefix / "share" / "ament_index" / "resource_index" / "rmw_typesupport"
        try:
            found |= {e.name for e in index.iterdir() if e.name.startswith("rmw_") and e.name != "rmw_implementation"}
        except OSError:
            continue
    return sorted(found)


@contextlib.contextmanager
def applied_environment(env: dict[str, str]):
    """Overlay ``env`` on this process's ``os.environ`` for the ``with`` block (restored afterwards).

    For a tool that joins a domain from its own process (``quad replay``): rcl and Fast DDS read
    ``ROS_DOMAIN_ID`` and the profile variables when a context and its participant are created.
    """
    saved = {key: os.environ.get(key) for key in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def udp_sockets_of(pid: int) -> list[tuple[str, int]]:
    """The (address, port) of every IPv4/IPv6 UDP socket the process ``pid`` has open (Linux).

    For tests and diagnostics: it is how the loopback-only claim above was checked, without ``ss``.
    """
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    found = []
    for table, family in (("/proc/net/udp", socket.AF_INET), ("/proc/net/udp6", socket.AF_INET6)):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if int(fields[9]) not in inodes:
                continue
            addr_hex, port_hex = fields[1].split(":")
            raw = bytes.fromhex(addr_hex)
            # /proc prints the address as host-order 32-bit words.
            raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            found.append((socket.inet_ntop(family, raw), int(port_hex, 16)))
    return sorted(found)
