"""A controller for the fnn-hil bench in Python, over wire ABI v1 (docs/wire.md).

    from fnn_hil_client import Link

    def step(x, xdot, x_ref, xdot_ref, t):      # the user's controller
        return [-(0.009 * x[0] + 0.113 * x[1])]

    Link.from_env().serve(step)                 # until the plant's last sample

`hil run SCENARIO --controller-cmd 'python my_controller.py' --allowed-delay S` starts it with
HIL_RUN_ID set. `serve` waits for the plant's run information, refuses another ABI version,
answers every sample with its `seq`, times the step into `compute_ns`, and returns after the
sample marked FLAG_END.

Over the network (`hil run ... --transport zenoh`, HIL_TRANSPORT=zenoh) `Link.from_env()` is a
`ZenohLink`: the same bytes over a zenoh peer session connected to HIL_ZENOH_CONNECT (install
the `zenoh` extra: `pip install fnn-hil-client[zenoh]`). `ZenohLink(run_id, connect=[...])`
opens one by hand on another host.
"""

import ctypes
import json
import os
import time

import iceoryx2 as iox2

ABI_VERSION = 1
MAX_STATES = 8
MAX_INPUTS = 4
FLAG_END = 1
STATUS_OK, STATUS_HELD, STATUS_ABORT = 0, 1, 2


class PlantSample(ctypes.Structure):
    """`fnn_hil::PlantSample.v1`, 328 bytes (docs/wire.md)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("sent_ns", ctypes.c_uint64),
        ("sim_time", ctypes.c_double),
        ("states", ctypes.c_uint32),
        ("inputs", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("x", ctypes.c_double * MAX_STATES),
        ("xdot", ctypes.c_double * MAX_STATES),
        ("u_applied", ctypes.c_double * MAX_INPUTS),
        ("x_ref", ctypes.c_double * MAX_STATES),
        ("xdot_ref", ctypes.c_double * MAX_STATES),
    ]

    @staticmethod
    def type_name():
        return "fnn_hil::PlantSample.v1"


# How long a client whose ports were refused keeps its declaration up before it exits.
DECLARATION_GRACE_S = 0.3


class Command(ctypes.Structure):
    """`fnn_hil::Command.v1`, 56 bytes (docs/wire.md)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("compute_ns", ctypes.c_uint64),
        ("u", ctypes.c_double * MAX_INPUTS),
        ("inputs", ctypes.c_uint32),
        ("status", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        return "fnn_hil::Command.v1"


def _type_name(payload):
    """The iceoryx2 type name the binding gives `payload`: its `type_name()`, else its class name."""
    return payload.type_name() if hasattr(payload, "type_name") else payload.__name__


def layout():
    """Every field's (name, offset, size) of both payloads, for the layout test."""
    out = {}
    for struct in (PlantSample, Command):
        out[struct.__name__] = [
            (name, getattr(struct, name).offset, getattr(struct, name).size)
            for name, _ in struct._fields_
        ]
        out[struct.__name__ + ".size"] = ctypes.sizeof(struct)
    return out


class AbiMismatch(RuntimeError):
    """The plant speaks another wire ABI version."""


class Serving:
    """What both links share: the serve loop over receive, send and wait."""

    def serve(self, step, idle_timeout_s=5.0):
        """Answers each newest sample with `step(x, xdot, x_ref, xdot_ref, t)` until the last
        one; returns the number answered. The step's own time goes into `compute_ns`. When it
        fell behind and several samples wait, the older ones are dropped: their deadlines have
        passed, and answering them would only make the newest late too (docs/wire.md)."""
        answered, last = 0, time.monotonic()
        while True:
            s = self.receive()
            if s is None:
                if time.monotonic() - last > idle_timeout_s:
                    raise TimeoutError(f"no sample for {idle_timeout_s} s: the plant is gone")
                self.wait()
                continue
            newer = self.receive()
            while newer is not None:
                s, newer = newer, self.receive()
            last = time.monotonic()
            n = s.states
            started = time.perf_counter_ns()
            u = step(list(s.x[:n]), list(s.xdot[:n]), list(s.x_ref[:n]), list(s.xdot_ref[:n]), s.sim_time)
            self.send(s.seq, u, time.perf_counter_ns() - started)
            answered += 1
            if s.flags & FLAG_END:
                return answered

    def _check_abi(self):
        if int(self.info.get("abi_version", "0")) != ABI_VERSION:
            raise AbiMismatch(
                f"the plant speaks wire ABI v{self.info.get('abi_version')}, "
                f"this client v{ABI_VERSION}"
            )
        self.states = [s for s in self.info.get("states", "").split(",") if s and s != "-"]


def _command(seq, u, compute_ns, status):
    command = Command(seq=seq, compute_ns=compute_ns, inputs=len(u), status=status)
    for i, v in enumerate(u):
        command.u[i] = v
    return command


def iceoryx2_config():
    """The iceoryx2 configuration file the plant uses (docs/wire.md): HIL_IOX2_CONFIG, else this
    user's private one if it exists; None for iceoryx2's shared default (HIL_IOX2_CONFIG=shared)."""
    named = os.environ.get("HIL_IOX2_CONFIG")
    if named == "shared":
        return None
    if named:
        return named
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    folder = (
        os.path.join(runtime, "fnn-hil")
        if runtime and os.path.isabs(runtime)
        else f"/tmp/fnn-hil-{os.getuid()}"
    )
    path = os.path.join(folder, "iceoryx2.toml")
    return path if os.path.exists(path) else None


class Link(Serving):
    """One run's link over iceoryx2, on the controller's side."""

    def __init__(self, run_id, timeout_s=10.0):
        iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
        self.run_id = run_id
        name = iox2.NodeName.new(f"controller/{run_id}")
        builder = iox2.NodeBuilder.new().name(name)
        config = iceoryx2_config()
        if config is not None:
            builder = builder.config(iox2.config.from_file(iox2.FilePath.new(config)))
        self.node = builder.create(iox2.ServiceType.Ipc)
        self._declared = self._declare()
        self.info = self._wait_for_info(timeout_s)
        self._check_abi()
        try:
            self.subscriber = self._service("sample", PlantSample).subscriber_builder().create()
            self.publisher = self._service("command", Command).publisher_builder().create()
        except Exception:
            # Ports of another type or size: the declaration names the difference to the plant,
            # which reads it while this process lives (it polls every millisecond).
            time.sleep(DECLARATION_GRACE_S)
            raise
        self._announced = self._announce(self.publisher.id.value)
        # Event mode (the plant notifies after each sample): sleep on the wake event between
        # samples instead of spinning.
        self.listener = None
        if self.info.get("notify") == "true":
            wake = self.node.service_builder(self._name("wake")).event().open_or_create()
            self.listener = wake.listener_builder().create()

    @classmethod
    def from_env(cls):
        """The link of the run `hil run --controller-cmd` started this process for: iceoryx2, or
        a ZenohLink when HIL_TRANSPORT is zenoh."""
        run_id = os.environ["HIL_RUN_ID"]
        if os.environ.get("HIL_TRANSPORT") == "zenoh":
            connect = [e for e in os.environ.get("HIL_ZENOH_CONNECT", "").split(",") if e]
            # A loopback run's per-run credentials (docs/network.md): the plant refuses others.
            user = os.environ.get("HIL_ZENOH_USER")
            credentials = (user, os.environ.get("HIL_ZENOH_PASSWORD", "")) if user else None
            return ZenohLink(run_id, connect=connect, credentials=credentials)
        return cls(run_id)

    def _name(self, what):
        return iox2.ServiceName.new(f"fnn-hil/{self.run_id}/{what}")

    def _declare(self):
        # What this client's payloads are, so that a plant of another ABI, type name or size
        # names the difference at once (docs/wire.md, "Discovery and the handshake").
        declared = {
            "abi_version": str(ABI_VERSION),
            "sample_type_name": _type_name(PlantSample),
            "sample_size": str(ctypes.sizeof(PlantSample)),
            "command_type_name": _type_name(Command),
            "command_size": str(ctypes.sizeof(Command)),
        }
        spec = iox2.AttributeSpecifier.new()
        for key, value in declared.items():
            spec = spec.define(iox2.AttributeKey.new(key), iox2.AttributeValue.new(value))
        return self.node.service_builder(self._name("controller-info")).event().create_with_attributes(spec)

    def _announce(self, publisher_id):
        # The plant applies commands from this publisher alone (docs/wire.md, "Who may answer").
        spec = iox2.AttributeSpecifier.new().define(
            iox2.AttributeKey.new("publisher_id"), iox2.AttributeValue.new(f"{publisher_id:x}")
        )
        name = self._name("controller-publisher")
        return self.node.service_builder(name).event().create_with_attributes(spec)

    def _wait_for_info(self, timeout_s):
        started = time.monotonic()
        while True:
            try:
                service = self.node.service_builder(self._name("info")).event().open()
                return {a.key.to_string(): a.value.to_string() for a in service.attributes.values}
            except iox2.EventOpenError:
                pass
            if time.monotonic() - started > timeout_s:
                raise TimeoutError(f"no plant published run {self.run_id} within {timeout_s} s")
            time.sleep(0.001)

    def _service(self, what, payload):
        return (
            self.node.service_builder(self._name(what))
            .publish_subscribe(payload)
            .max_publishers(1)
            .max_subscribers(2)
            .history_size(0)
            .subscriber_max_buffer_size(4)
            .open_or_create()
        )

    def receive(self):
        """The next sample (a ctypes PlantSample copy), or None if none waits."""
        sample = self.subscriber.receive()
        if sample is None:
            return None
        value = PlantSample.from_buffer_copy(sample.payload().contents)
        sample.delete()
        return value

    def send(self, seq, u, compute_ns, status=STATUS_OK):
        """Answers sample `seq` with the command `u` (a sequence of inputs)."""
        self.publisher.send_copy(_command(seq, u, compute_ns, status))

    def wait(self, timeout_s=0.01):
        """In event mode, sleeps until the plant's next notification or `timeout_s`; in spin
        mode returns at once."""
        if self.listener is not None:
            self.listener.timed_wait(iox2.Duration.from_secs_f64(timeout_s))


class ZenohLink(Serving):
    """One run's link over a zenoh peer session (docs/network.md): the same 328- and 56-byte
    payloads on `fnn-hil/RUN/sample` and `fnn-hil/RUN/command`, the run information from the
    plant's queryable `fnn-hil/RUN/info`, and a liveliness token declaring this ABI."""

    def __init__(self, run_id, connect=(), listen=(), timeout_s=10.0, credentials=None):
        import zenoh

        self.run_id = run_id
        config = zenoh.Config()
        config.insert_json5("mode", '"peer"')
        if credentials is not None:
            config.insert_json5("transport/auth/usrpwd/user", json.dumps(credentials[0]))
            config.insert_json5("transport/auth/usrpwd/password", json.dumps(credentials[1]))
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("scouting/gossip/enabled", "false")
        self.session = zenoh.open(config)
        base = f"fnn-hil/{run_id}"
        self.subscriber = self.session.declare_subscriber(f"{base}/sample")
        self.publisher = self.session.declare_publisher(f"{base}/command", express=True)
        self.token = self.session.liveliness().declare_token(
            f"{base}/alive/controller/abi-{ABI_VERSION}"
        )
        self.info = self._wait_for_info(f"{base}/info", timeout_s)
        self._check_abi()
        self.event = self.info.get("notify") == "true"

    def _wait_for_info(self, key, timeout_s):
        started = time.monotonic()
        while time.monotonic() - started < timeout_s:
            for reply in self.session.get(key, timeout=0.2):
                if reply.ok is not None:
                    return json.loads(reply.ok.payload.to_bytes())
            time.sleep(0.01)
        raise TimeoutError(f"no plant answered for run {self.run_id} within {timeout_s} s")

    def receive(self):
        """The next sample (a ctypes PlantSample), or None if none waits."""
        while True:
            sample = self.subscriber.try_recv()
            if sample is None:
                return None
            data = sample.payload.to_bytes()
            if len(data) == ctypes.sizeof(PlantSample):
                return PlantSample.from_buffer_copy(data)

    def send(self, seq, u, compute_ns, status=STATUS_OK):
        """Answers sample `seq` with the command `u` (a sequence of inputs)."""
        self.publisher.put(bytes(_command(seq, u, compute_ns, status)))

    def wait(self, timeout_s=0.0002):
        """Between samples: a short sleep in event mode, none in spin mode."""
        if self.event:
            time.sleep(timeout_s)
