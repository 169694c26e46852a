"""The robust agent's policy distillation step in a second process.

Why: a robust DDQN update is mostly torch's per-operation dispatch on small matrices, which
holds the GIL (two threads were slower, docs/performance.md), and the policy networks are 40 %
of it. Given the batch, the policy's work is independent of the Q networks' until pi* and
after it, so a second process does it on the other core in two phases per update:

1. ``begin``: pi_B at s and s' (the policy's target copy), returned at once, then the
   online policy's forward at s, while the parent runs the Q networks' forwards;
2. ``finish`` with pi*: the behaviour policy at the next state the UAV will act in
   (returned at once: the parent acts with it), then the distillation loss, backward and Adam
   step, while the parent runs the Q networks' backward and step and the next steps.

The parent does not wait for the step: it acts, steps the simulator and draws the next batch
(``begin`` of the next update) meanwhile, and waits only where it reads the policy's weights
(``settle``). So the two phases of consecutive updates overlap, and the feature buffer is
double (the child's backward still needs the inputs of its forward).

It does the same floating-point operations as the in-process update on the same inputs, so
the weights are the same bit for bit (tests/test_policy_worker.py).

How: the policy's parameters and the exchange buffers (features, pi_B, pi*) are memory-mapped
files (in /dev/shm where it exists) that both processes map, so no weights are copied; the
child owns the policy's Adam state and hands it back for checkpoints. The child is a plain
``python -m uavtl_cli.agents.policy_worker FD`` (not ``multiprocessing``), so a user's script
needs no ``if __name__ == "__main__"`` guard; messages go over a socket pair.

(One module past 400 lines: both ends of the pipe protocol, parent and child, stay in one
file so that a change to a message is made on both sides at once.)
"""

from __future__ import annotations

import functools
import io
import math
import os
import pickle
import signal
import socket
import subprocess
import sys
import tempfile
from multiprocessing.connection import Connection
from pathlib import Path

import torch

from uavtl_cli.errors import UavtlError
from uavtl_cli.machine import usable_cores


def _mapped(path: str, shape: tuple[int, ...]) -> torch.Tensor:
    """A float32 tensor of ``shape`` backed by the shared file ``path``."""
    n = math.prod(shape)
    return torch.from_file(path, shared=True, size=max(n, 1), dtype=torch.float32)[:n].view(shape)


def _to_bytes(obj) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def _from_bytes(data: bytes):
    return torch.load(io.BytesIO(data), weights_only=True)


def _send(conn: Connection, *msg) -> None:
    conn.send_bytes(pickle.dumps(msg))


def _recv(conn: Connection) -> tuple:
    return pickle.loads(conn.recv_bytes())


def _send_to_parent(conn: Connection, *msg) -> bool:
    """Send a reply; False once the parent is gone (one interrupted mid-exchange closes the
    socket without reading what is left): an end, not an error to print a traceback for."""
    return _send_bytes_to_parent(conn, pickle.dumps(msg))


def _send_bytes_to_parent(conn: Connection, data: bytes) -> bool:
    try:
        conn.send_bytes(data)
    except (BrokenPipeError, ConnectionResetError):
        return False
    return True


def _recv_from_parent(conn: Connection) -> tuple | None:
    """The parent's next request, or None once it is gone. A parent killed (SIGTERM, SIGKILL)
    with a reply unread resets the socket instead of closing it: that is an end, not an error
    to print a traceback for."""
    try:
        return _recv(conn)
    except (EOFError, ConnectionResetError, BrokenPipeError):
        return None


class PolicyProcessError(UavtlError):
    """The policy process stopped under a run (killed, out of memory); the run resumes from
    its last checkpoint, with ``policy_process: false`` if it keeps happening."""


# "auto" gives the policy step its own process only for runs long enough to repay its start
# (a few seconds to spawn it and import torch) and where a second core exists.
POLICY_PROCESS_MIN_EPISODES = 1000


def wants_policy_process(cfg: dict, device: torch.device) -> bool:
    """``policy_process``: true, false, or null (auto): on for a CPU run of at least
    POLICY_PROCESS_MIN_EPISODES episodes with one torch thread (the training default; the
    child uses the parent's count, and idle OpenMP threads of two processes spin against
    each other) on a machine with two or more usable cores, unless POLICY_PROCESS_ENV says
    otherwise. It changes the speed only: the weights are the same either way."""
    from uavtl_cli.config.training import POLICY_PROCESS_ENV  # not needed by the child

    mode = cfg["policy_process"]
    if mode is False or device.type != "cpu":
        return False
    if mode is True:
        return True
    if os.environ.get(POLICY_PROCESS_ENV) in ("0", "1"):
        return os.environ[POLICY_PROCESS_ENV] == "1"
    return (
        usable_cores() >= 2
        and torch.get_num_threads() == 1
        and cfg["episodes"] >= POLICY_PROCESS_MIN_EPISODES
    )


def serve(conn: Connection) -> None:
    """The child's loop: a setup message, then one reply per request."""
    from uavtl_cli.agents.networks import PolicyNetwork, distillation_loss

    # Ctrl-C reaches the whole process group; the parent decides when to stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    setup = _recv_from_parent(conn)
    if setup is None:
        return
    _, spec, files, opt_state, threads = setup
    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)
    policy, policy_target = PolicyNetwork(*spec), PolicyNetwork(*spec)
    with torch.no_grad():
        for net, key in ((policy, "policy"), (policy_target, "policy_target")):
            for p, (path, shape) in zip(net.parameters(), files[key], strict=True):
                p.data = _mapped(path, shape)
    feats = [_mapped(*files[k]) for k in ("feat0", "feat1")]
    pi_b, target = (_mapped(*files[k]) for k in ("pi_b", "target"))
    act_obs, act_probs = (_mapped(*files[k]) for k in ("act_obs", "act_probs"))
    opt = torch.optim.Adam(policy.parameters(), fused=True)
    opt.load_state_dict(_from_bytes(opt_state))
    if not _send_to_parent(conn, "ready"):
        return
    logp = None
    while True:
        request = _recv_from_parent(conn)
        if request is None:
            return
        kind, *args = request
        if kind == "begin":
            k, rows, n = args
            feat = feats[k]
            with torch.no_grad():
                pi_b[:rows].copy_(policy_target.head_probs(feat[:rows]))
            if not _send_to_parent(conn, "pi_b", None):
                return
            logp = policy.head_log_probs(feat[:n])
        elif kind == "finish":
            n, lr, act = args
            if act:  # the next action's distribution, from the weights before this step
                with torch.no_grad():
                    act_probs.copy_(policy.probs(act_obs))
                if not _send_to_parent(conn, "probs", None):
                    return
            for group in opt.param_groups:
                group["lr"] = lr
            loss = distillation_loss(target[:n], logp)
            opt.zero_grad()
            loss.backward()
            opt.step()
            logp = None
            if not _send_to_parent(conn, "done", loss.item()):
                return
        elif kind == "get_state":
            if not _send_bytes_to_parent(conn, _to_bytes(opt.state_dict())):
                return
        elif kind == "set_state":
            opt.load_state_dict(_from_bytes(args[0]))
            if not _send_to_parent(conn, None):
                return
        else:  # "stop"
            return


def _exchange(method):
    """Mark the worker out of step if ``method`` stops half-way. Ctrl-C raises
    KeyboardInterrupt between any two bytecodes: inside a read (part of a reply consumed) or
    after a request before its reply is listed as pending. The replies then no longer match the
    requests, so no further exchange is tried and ``close`` stops the child without one (an
    interrupted run resumes from its last checkpoint, which holds the policy's Adam state)."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        if self.out_of_step:
            raise PolicyProcessError(
                "the exchange with the policy process was interrupted; resume the run"
            )
        try:
            return method(self, *args, **kwargs)
        except BaseException:
            self.out_of_step = True
            raise

    return wrapper


class PolicyWorker:
    """Runs the policy networks' part of each robust update in a child process (see the
    module doc).

    Per update: ``begin`` (features at s and s'), ``baseline_probs`` (pi_B, waits), ``finish``
    (pi*, and the state of the next action if the episode goes on), ``act_probs`` (that
    action's distribution, waits), ``result`` (the distillation loss, waits for the step).
    Replies come in the order of the requests; each wait reads up to the one it needs. After
    ``settle`` the shared parameters are at rest and the parent may read them (acting,
    evaluation, target copies, checkpoints) and write them in place (``load_state_dict``)."""

    def __init__(
        self,
        policy: torch.nn.Module,
        policy_target: torch.nn.Module,
        spec: tuple,
        optimizer: torch.optim.Optimizer,
        rows: int,
        feat_dim: int,
        n_actions: int,
        obs_dim: int,
    ):
        shm = "/dev/shm" if os.path.isdir("/dev/shm") else None
        tmp = tempfile.TemporaryDirectory(prefix="uavtl-policy-", dir=shm)
        files: dict = {}
        with torch.no_grad():  # the parent's parameters move onto the shared files, in place
            for key, net in (("policy", policy), ("policy_target", policy_target)):
                files[key] = []
                for i, p in enumerate(net.parameters()):
                    path = str(Path(tmp.name) / f"{key}{i}")
                    mapped = _mapped(path, tuple(p.shape))
                    mapped.copy_(p)
                    p.data = mapped
                    files[key].append((path, tuple(p.shape)))
        shapes = {
            "feat0": (rows, feat_dim),
            "feat1": (rows, feat_dim),
            "pi_b": (rows, n_actions),
            "target": (rows, n_actions),
            "act_obs": (1, obs_dim),
            "act_probs": (1, n_actions),
        }
        for key, shape in shapes.items():
            files[key] = (str(Path(tmp.name) / key), shape)
        self.feats = [_mapped(*files[k]) for k in ("feat0", "feat1")]
        self.pi_b, self.target = (_mapped(*files[k]) for k in ("pi_b", "target"))
        self.act_obs, self.probs = (_mapped(*files[k]) for k in ("act_obs", "act_probs"))
        self.parity = 0  # which feature buffer the next update writes
        parent, child = socket.socketpair()
        package_root = str(Path(__file__).resolve().parents[2])
        path = [package_root, *filter(None, [os.environ.get("PYTHONPATH")])]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "uavtl_cli.agents.policy_worker", str(child.fileno())],
            pass_fds=(child.fileno(),),
            env={**os.environ, "PYTHONPATH": os.pathsep.join(path)},
        )
        child.close()
        self.conn = Connection(parent.detach())
        self.pending: list[str] = []  # the kinds of the replies still to read, in order
        self.ready: set[str] = set()  # replies read before they were asked for
        self.loss = float("nan")  # the latest finished step's distillation loss
        self.out_of_step = False  # an exchange stopped half-way (see _exchange)
        opt_state = _to_bytes(optimizer.state_dict())
        try:
            self._request("setup", spec, files, opt_state, torch.get_num_threads())
            self._reply()  # "ready"
        finally:
            # Both processes have mapped the files (or the child failed): their names can go
            # (the mappings stay), so nothing is left in /dev/shm even if a process is killed.
            tmp.cleanup()

    @_exchange
    def begin(self, features: torch.Tensor, n: int) -> None:
        """Start an update on the encoded batch ``features`` (rows: s, then s'; the first
        ``n`` are the distillation rows)."""
        self._wait_for("pi_b")  # an update at a time: the previous one has its pi_B
        self.ready.discard("pi_b")
        rows = features.shape[0]
        self.feats[self.parity][:rows].copy_(features)
        self._request("begin", self.parity, rows, n)
        self.parity ^= 1
        self.rows, self.n = rows, n
        self.pending.append("pi_b")

    def _request(self, *msg) -> None:
        try:
            _send(self.conn, *msg)
        except OSError as exc:  # BrokenPipeError, ConnectionResetError
            raise self._stopped() from exc

    def _stopped(self) -> PolicyProcessError:
        return PolicyProcessError(
            f"the policy process stopped (exit code {self.proc.poll()}); resume the run, or "
            "set policy_process: false in the training config"
        )

    def _reply(self):
        try:
            return _recv(self.conn)
        except (EOFError, OSError) as exc:
            raise self._stopped() from exc

    def _read_one(self) -> None:
        expected = self.pending.pop(0)
        kind, payload = self._reply()
        if kind != expected:  # a protocol error, not a user's: fail loudly
            raise RuntimeError(f"policy process replied {kind!r}, expected {expected!r}")
        if kind == "done":
            self.loss = payload
        else:
            self.ready.add(kind)

    def _wait_for(self, kind: str) -> None:
        """Read the replies up to the pending one of ``kind`` (at most one of each kind is
        pending: an update's requests are answered before the next update's)."""
        while kind in self.pending:
            self._read_one()

    @_exchange
    def baseline_probs(self) -> torch.Tensor:
        """pi_B(.|s) and pi_B(.|s') of the update ``begin`` started (a view: copy to keep)."""
        self._wait_for("pi_b")
        self.ready.discard("pi_b")
        return self.pi_b[: self.rows]

    @_exchange
    def finish(self, target_pi: torch.Tensor, lr: float, act_obs: torch.Tensor | None) -> None:
        """Hand over pi* and start the step; with ``act_obs`` ((1, obs_dim), the state of the
        next action) the child first computes the behaviour policy there (``act_probs``)."""
        self.target[: self.n].copy_(target_pi)
        act = act_obs is not None
        if act:
            self.act_obs.copy_(act_obs)
        self.ready.discard("probs")
        self._request("finish", self.n, float(lr), act)
        self.pending += ["probs", "done"] if act else ["done"]

    @_exchange
    def act_probs(self) -> torch.Tensor | None:
        """pi_hat(.|s) at the ``act_obs`` of the latest ``finish`` (before its step), or None
        if it was not asked for."""
        self._wait_for("probs")
        if "probs" not in self.ready:
            return None
        self.ready.discard("probs")
        return self.probs.clone()

    @_exchange
    def result(self) -> float:
        """The latest step's distillation loss, once the step is done (its weights at rest)."""
        self._wait_for("done")
        return self.loss

    @_exchange
    def optimizer_state(self) -> dict:
        self.settle()
        self._request("get_state")
        try:
            return _from_bytes(self.conn.recv_bytes())
        except (EOFError, OSError) as exc:
            raise self._stopped() from exc

    @_exchange
    def load_optimizer_state(self, state: dict) -> None:
        self.settle()
        self._request("set_state", _to_bytes(state))
        self._reply()

    @_exchange
    def settle(self) -> None:
        """Wait until the child has answered every request: the weights are at rest."""
        while self.pending:
            self._read_one()

    def close(self) -> None:
        """Stop the child. The parameters stay on their mapped memory as long as the tensors
        live. Out of step (an interrupted exchange), the socket is closed without a word: the
        child reads that as the end, or finds it closed when it replies."""
        if not self.out_of_step:
            try:
                self.settle()
                _send(self.conn, "stop")
            except (PolicyProcessError, OSError):  # already gone
                pass
        self.conn.close()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


if __name__ == "__main__":
    serve(Connection(int(sys.argv[1])))
    os._exit(0)  # nothing to flush; torch's interpreter teardown took over a second
