"""The robust agent's policy distillation step in a second process.

Why: a robust DDQN update is mostly torch's per-operation dispatch on small matrices, which
holds the GIL (two threads were slower, docs/performance.md), and the policy networks are 40 %
of it. Given the batch, the policy's work is independent of the Q networks' until pi* and
after it, so a second process does it on the other core in two phases per update:

1. ``begin``: pi_B at s and s' (the policy's target copy), returned at once, then the
   online policy's forward at s, while the parent runs the Q networks' forwards;
2. ``finish`` with pi*: the distillation loss, backward and Adam step, while the parent runs
   the Q networks' backward and step.

It does the same floating-point operations as the in-process update on the same inputs, so
the weights are the same bit for bit (tests/test_policy_worker.py).

How: the policy's parameters and the exchange buffers (features, pi_B, pi*) are memory-mapped
files (in /dev/shm where it exists) that both processes map, so no weights are copied; the
child owns the policy's Adam state and hands it back for checkpoints. The child is a plain
``python -m uavtl_cli.agents.policy_worker FD`` (not ``multiprocessing``), so a user's script
needs no ``if __name__ == "__main__"`` guard; messages go over a socket pair.
"""

from __future__ import annotations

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


class PolicyProcessError(UavtlError):
    """The policy process stopped under a run (killed, out of memory); the run resumes from
    its last checkpoint, with ``policy_process: false`` if it keeps happening."""


def serve(conn: Connection) -> None:
    """The child's loop: a setup message, then one reply per request."""
    from uavtl_cli.agents.networks import PolicyNetwork, distillation_loss

    # Ctrl-C reaches the whole process group; the parent decides when to stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _, spec, files, opt_state, threads = _recv(conn)
    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)
    policy, policy_target = PolicyNetwork(*spec), PolicyNetwork(*spec)
    with torch.no_grad():
        for net, key in ((policy, "policy"), (policy_target, "policy_target")):
            for p, (path, shape) in zip(net.parameters(), files[key], strict=True):
                p.data = _mapped(path, shape)
    feat, pi_b, target = (_mapped(*files[k]) for k in ("feat", "pi_b", "target"))
    opt = torch.optim.Adam(policy.parameters(), fused=True)
    opt.load_state_dict(_from_bytes(opt_state))
    _send(conn, "ready")
    logp = None
    while True:
        try:
            kind, *args = _recv(conn)
        except EOFError:  # the parent is gone
            return
        if kind == "begin":
            rows, n = args
            with torch.no_grad():
                pi_b[:rows].copy_(policy_target.head_probs(feat[:rows]))
            _send(conn, "pi_b")
            logp = policy.head_log_probs(feat[:n])
        elif kind == "finish":
            n, lr = args
            for group in opt.param_groups:
                group["lr"] = lr
            loss = distillation_loss(target[:n], logp)
            opt.zero_grad()
            loss.backward()
            opt.step()
            logp = None
            _send(conn, loss.item())
        elif kind == "get_state":
            conn.send_bytes(_to_bytes(opt.state_dict()))
        elif kind == "set_state":
            opt.load_state_dict(_from_bytes(args[0]))
            _send(conn, None)
        else:  # "stop"
            return


class PolicyWorker:
    """Runs the policy networks' part of each robust update in a child process (see the
    module doc).

    Per update: ``begin`` (features at s and s'), ``baseline_probs`` (pi_B, waits), ``finish``
    (pi*), ``result`` (the distillation loss, waits). After a ``result`` the shared parameters
    are settled and the parent may read them (acting, evaluation, target copies, checkpoints)
    and write them in place (``load_state_dict``)."""

    def __init__(
        self,
        policy: torch.nn.Module,
        policy_target: torch.nn.Module,
        spec: tuple,
        optimizer: torch.optim.Optimizer,
        rows: int,
        feat_dim: int,
        n_actions: int,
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
        for key, cols in (("feat", feat_dim), ("pi_b", n_actions), ("target", n_actions)):
            files[key] = (str(Path(tmp.name) / key), (rows, cols))
        self.feat, self.pi_b, self.target = (_mapped(*files[k]) for k in ("feat", "pi_b", "target"))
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
        self.pending = 0  # replies still to read
        opt_state = _to_bytes(optimizer.state_dict())
        try:
            self._request("setup", spec, files, opt_state, torch.get_num_threads())
            self._reply()
        finally:
            # Both processes have mapped the files (or the child failed): their names can go
            # (the mappings stay), so nothing is left in /dev/shm even if a process is killed.
            tmp.cleanup()

    def begin(self, features: torch.Tensor, n: int) -> None:
        """Start an update on the encoded batch ``features`` (rows: s, then s'; the first
        ``n`` are the distillation rows)."""
        self._settle()
        rows = features.shape[0]
        self.feat[:rows].copy_(features)
        self.rows = rows
        self._request("begin", rows, n)
        self.n, self.pending = n, 1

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

    def baseline_probs(self) -> torch.Tensor:
        """pi_B(.|s) and pi_B(.|s') of the update ``begin`` started (a view: copy to keep)."""
        self._reply()
        self.pending = 0
        return self.pi_b[: self.rows]

    def finish(self, target_pi: torch.Tensor, lr: float) -> None:
        self.target[: self.n].copy_(target_pi)
        self._request("finish", self.n, float(lr))
        self.pending = 1

    def result(self) -> float:
        self.pending = 0
        return self._reply()[0]

    def optimizer_state(self) -> dict:
        self._settle()
        self._request("get_state")
        try:
            return _from_bytes(self.conn.recv_bytes())
        except (EOFError, OSError) as exc:
            raise self._stopped() from exc

    def load_optimizer_state(self, state: dict) -> None:
        self._settle()
        self._request("set_state", _to_bytes(state))
        self._reply()

    def _settle(self) -> None:
        if self.pending:
            self.result()

    def close(self) -> None:
        """Stop the child. The parameters stay on their mapped memory as long as the tensors
        live."""
        try:
            self._settle()
            _send(self.conn, "stop")
        except (PolicyProcessError, OSError):  # already gone
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.conn.close()


if __name__ == "__main__":
    serve(Connection(int(sys.argv[1])))
    os._exit(0)  # nothing to flush; torch's interpreter teardown took over a second
