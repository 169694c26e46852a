"""The robust agent's policy step in a second process (``policy_process``) changes the speed
only: the same seed gives the same weights, optimiser state, logs and checkpoints bit for bit,
and checkpoints move freely between the two modes."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.test_training import SMALL as TRAIN_SMALL
from tests.test_training import _evals, _logs, world  # noqa: F401  (fixture)
from uavtl_cli.config.training import resolve_training
from uavtl_cli.sim.core import UAVBatch
from uavtl_cli.training.loop import Trainer, load_checkpoint, make_agent
from uavtl_cli.training.runs import RunDir, write_run_files


@pytest.fixture(autouse=True)
def one_torch_thread():
    """As training runs (``torch_threads: 1``): the child uses the parent's thread count."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


MODES = {"on": True, "off": False, "auto": None}  # the YAML values true, false, null


def _cfg(mode: str, **extra) -> dict:
    return resolve_training(
        {**TRAIN_SMALL, "algo": "robust", "policy_process": MODES[mode], **extra}
    )


def _filled_agent(w, mode: str, seed: int = 0, **robust):
    """A robust agent with a few hundred transitions of its own behaviour in the replay, stored
    by the training loop's own episodes (no updates: the tests call ``learn`` themselves)."""
    extra = {"robust": {**TRAIN_SMALL["robust"], **robust}} if robust else {}
    cfg = _cfg(mode, seed=seed, learning_starts=10**9, **extra)
    unused = RunDir(Path(tempfile.gettempdir()) / "uavtl-test-unused-run")  # nothing is written
    trainer = Trainer(unused, cfg, w, {"episodes": 40, "seed": 1})
    batch = UAVBatch(w, 1)
    while trainer.agent.replay.size < 300:
        trainer.run_episode(batch)
        trainer.agent.end_episode()
    return trainer.agent


def _assert_same_state(a: dict, b: dict) -> None:
    for name, state in a["modules"].items():
        for key, tensor in state.items():
            assert torch.equal(tensor, b["modules"][name][key]), (name, key)
    for name, opt in a["optimizers"].items():
        other = b["optimizers"][name]
        assert opt["param_groups"] == other["param_groups"], name
        assert opt["state"].keys() == other["state"].keys(), name
        for i, slots in opt["state"].items():
            for key, tensor in slots.items():
                assert torch.equal(tensor, other["state"][i][key]), (name, i, key)
    assert a["counters"] == b["counters"]


def _leftover_files() -> list[str]:
    shm = Path("/dev/shm")
    return sorted(p.name for p in shm.glob("uavtl-policy-*")) if shm.is_dir() else []


@pytest.mark.slow
def test_updates_in_the_policy_process_equal_the_in_process_ones(world):  # noqa: F811
    w, _ = world
    before = _leftover_files()
    inline, remote = _filled_agent(w, "off"), _filled_agent(w, "on")
    for _ in range(40):
        stats_inline, stats_remote = inline.learn(), remote.learn()
        assert stats_inline == stats_remote  # the same losses, to the last bit
        assert inline.latest_policy_loss() == remote.latest_policy_loss()
    assert inline.policy_worker is None
    worker = remote.policy_worker
    assert worker is not None and worker.proc.poll() is None  # a live child did the work
    _assert_same_state(inline.state_dict(), remote.state_dict())
    # the shared files are unlinked once mapped; closing stops the child
    assert _leftover_files() == before
    remote.close()
    assert worker.proc.poll() is not None and remote.policy_worker is None
    # the Adam state came back with close, so a later update starts a new child from it
    inline.learn(), remote.learn()
    _assert_same_state(inline.state_dict(), remote.state_dict())
    remote.close()


@pytest.mark.slow
def test_cut_cost_targets_leave_the_policy_process_bit_for_bit(world):  # noqa: F811
    """robust.cost_trace_cut changes only the parent's Q_C targets: the updates with the
    policy step in the child are the in-process ones to the last bit."""
    w, _ = world
    inline = _filled_agent(w, "off", cost_trace_cut=0.0)
    remote = _filled_agent(w, "on", cost_trace_cut=0.0)
    b = inline.replay.sample(16, np.random.default_rng(0), 1.0)
    assert inline.replay.continuations(b.idx).valid.any()
    for _ in range(40):
        assert inline.learn() == remote.learn()
        assert inline.latest_policy_loss() == remote.latest_policy_loss()
    _assert_same_state(inline.state_dict(), remote.state_dict())
    remote.close()


@pytest.mark.slow
def test_mid_episode_the_child_acts_ahead_and_the_next_batch_is_drawn_early(world):  # noqa: F811
    """Inside an episode an update computes the next action's distribution before its
    policy step and draws the next batch; the child then hands the distribution over and
    steps while the parent goes on. The actions, losses and weights match in-process."""
    w, _ = world
    agents = [_filled_agent(w, mode) for mode in ("off", "on")]
    for agent in agents:
        agent.cfg = {**agent.cfg, "learning_starts": 1}
    obs = np.array([0.21, 0.37], np.float32)
    for step in range(60):
        nxt = np.clip(obs + np.float32(0.01) * (step % 3 - 1), 0.0, 1.0).astype(np.float32)
        end = step == 29  # one episode boundary in the middle
        actions = []
        for agent in agents:
            actions.append(agent.explore(obs, step))
            agent.observe(obs, actions[-1], 0.7, float(step % 2), -1.7, nxt, False, end)
            assert (agent.prefetched is not None) == (not end)
            assert (agent.act_cache is not None) == (not end)
            if end:
                agent.end_episode()
        assert actions[0] == actions[1]
        assert agents[0].latest_policy_loss() == agents[1].latest_policy_loss()
        obs = nxt
    assert agents[1].policy_worker is not None
    _assert_same_state(agents[0].state_dict(), agents[1].state_dict())
    # the cached distribution is the policy's before the latest step (not after it)
    inline = agents[0]
    with torch.no_grad():
        after = inline.policy.probs(inline.tensor(obs[None]))
    assert not torch.equal(inline.act_cache[1], after)
    agents[1].close()


@pytest.mark.slow
def test_a_running_policy_process_takes_a_loaded_state(world):  # noqa: F811
    """load_state_dict while the child runs: it gets the loaded Adam state, and the shared
    parameters take the loaded weights in place."""
    w, _ = world
    source = _filled_agent(w, "on", seed=0)
    for _ in range(15):
        source.learn()
    saved = source.state_dict()
    reference = _filled_agent(w, "off", seed=0)
    for _ in range(15):
        reference.learn()
    target = _filled_agent(w, "on", seed=1)  # other weights, replay and Adam state
    target.learn()
    assert target.policy_worker is not None
    target.load_state_dict(saved)
    for _ in range(10):
        assert target.learn() == reference.learn()
    _assert_same_state(reference.state_dict(), target.state_dict())
    source.close(), target.close()


def _train(root: Path, world, mode: str, stop_after=None):  # noqa: F811
    w, scenario = world
    run = RunDir(root)
    tcfg = _cfg(mode)
    if not run.config.exists():
        write_run_files(
            run, {"scenario": scenario, "training": tcfg, "band": "sub6", "env": "tiny"}, "x"
        )
    return Trainer(run, tcfg, w, scenario["evaluation"]).train(stop_after=stop_after)


@pytest.mark.slow
def test_a_run_with_the_policy_process_resumes_to_the_in_process_run(tmp_path, world):  # noqa: F811
    full = _train(tmp_path / "off", world, "off")
    # killed at episode 12 (latest.pt at episode 10) and resumed, both with the process
    assert _train(tmp_path / "cut", world, "on", stop_after=12) is None
    resumed = _train(tmp_path / "cut", world, "on")
    assert _logs(tmp_path / "cut") == _logs(tmp_path / "off")
    assert _evals(tmp_path / "cut") == _evals(tmp_path / "off")
    a = load_checkpoint(tmp_path / "off" / "checkpoints" / "latest.pt")["agent"]
    b = load_checkpoint(tmp_path / "cut" / "checkpoints" / "latest.pt")["agent"]
    _assert_same_state(a, b)  # the same checkpoint layout too: the modes can swap on resume
    assert {**full, "run": None} == {**resumed, "run": None}


@pytest.mark.parametrize(
    ("mode", "episodes", "device", "expected"),
    [
        ("off", 5000, "cpu", False),
        ("on", 10, "cpu", True),
        ("auto", 5000, "cpu", len(os.sched_getaffinity(0)) >= 2),
        ("auto", 999, "cpu", False),  # too short to repay the child's start
        ("on", 10, "cuda", False),  # the shared files hold CPU tensors only
    ],
)
def test_when_the_policy_process_is_used(world, mode, episodes, device, expected):  # noqa: F811
    w, _ = world
    agent = make_agent(_cfg(mode, episodes=episodes), w, "cpu")
    agent.device = torch.device(device)  # the rule only; this machine may have no GPU
    assert agent.wants_policy_process() is expected


def test_auto_keeps_the_policy_in_process_with_several_torch_threads(world):  # noqa: F811
    w, _ = world
    agent = make_agent(_cfg("auto", episodes=5000), w, "cpu")
    torch.set_num_threads(2)
    assert agent.wants_policy_process() is False


def test_the_environment_overrides_auto_only(world, monkeypatch):  # noqa: F811
    """A sweep that runs one job per core turns auto off (reproduce's workers set it)."""
    from uavtl_cli.config.training import POLICY_PROCESS_ENV
    from uavtl_cli.reproduce.jobs import single_threaded

    w, _ = world
    monkeypatch.delenv(POLICY_PROCESS_ENV, raising=False)
    monkeypatch.setattr(os, "environ", dict(os.environ))  # single_threaded writes to it
    single_threaded()
    torch.set_num_threads(1)
    assert os.environ[POLICY_PROCESS_ENV] == "0"
    assert make_agent(_cfg("auto", episodes=5000), w, "cpu").wants_policy_process() is False
    assert make_agent(_cfg("on", episodes=5000), w, "cpu").wants_policy_process() is True
    os.environ[POLICY_PROCESS_ENV] = "1"
    assert make_agent(_cfg("auto", episodes=10), w, "cpu").wants_policy_process() is True


@pytest.mark.slow
def test_the_child_ends_with_its_parent_and_a_dead_child_is_a_clear_error(world, tmp_path):  # noqa: F811
    """SIGKILL of the training process: the child sees the socket close and exits. A child
    that dies under a run gives a PolicyProcessError (a one-line CLI error), not a hang."""
    import signal
    import subprocess
    import sys
    import time

    from uavtl_cli.agents.policy_worker import PolicyProcessError

    script = tmp_path / "parent.py"
    script.write_text(
        "import sys, time, torch\n"
        "from tests.test_policy_worker import _filled_agent, MODES\n"
        "from tests.test_training import SCENARIO\n"
        "from uavtl_cli.config.scenario import resolve\n"
        "from uavtl_cli.maps.builder import build_city_map\n"
        "from uavtl_cli.sim.world import world_from_city\n"
        "torch.set_num_threads(1)\n"
        "w = world_from_city(build_city_map(resolve(SCENARIO, 'test')), 'sub6')\n"
        "a = _filled_agent(w, 'on')\n"
        "a.learn()\n"
        "print(a.policy_worker.proc.pid, flush=True)\n"
        "time.sleep(120)\n"
    )
    root = Path(__file__).resolve().parents[1]
    parent = subprocess.Popen(
        [sys.executable, str(script)],
        cwd=root,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(root)},
    )
    try:
        child = int(parent.stdout.readline())
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and Path(f"/proc/{child}").exists():
            status = Path(f"/proc/{child}/stat").read_text().split()[2]
            if status == "Z":  # exited, waiting for init to reap it
                break
            time.sleep(0.1)
        alive = Path(f"/proc/{child}").exists() and (
            Path(f"/proc/{child}/stat").read_text().split()[2] != "Z"
        )
        assert not alive, "the policy process outlived its parent"
    finally:
        parent.kill()

    w, _ = world
    agent = _filled_agent(w, "on")
    agent.learn()
    agent.policy_worker.proc.kill()
    agent.policy_worker.proc.wait()
    with pytest.raises(PolicyProcessError, match="policy process stopped"):
        agent.learn()
    agent.close()  # the training loop's cleanup after that error must not raise again
    assert agent.policy_worker is None


@pytest.mark.parametrize("gone", [EOFError, ConnectionResetError, BrokenPipeError])
def test_a_parent_gone_mid_message_ends_the_child_quietly(gone):
    """A parent killed with a reply unread resets the socket: the child must read that as the
    end (None), as it reads a closed socket, not die with a traceback."""
    from uavtl_cli.agents.policy_worker import _recv_from_parent

    class GoneParent:
        def recv_bytes(self):
            raise gone()

    assert _recv_from_parent(GoneParent()) is None


@pytest.mark.slow
@pytest.mark.parametrize("consumed", [0, 4])
def test_ctrl_c_mid_exchange_stops_the_child_without_another_exchange(world, consumed):  # noqa: F811
    """Ctrl-C can land while a reply is awaited (nothing read: the reply is no longer listed as
    pending but still in the socket) or inside a read (part of it consumed): the replies then no
    longer match the requests. The cleanup on the way out must not try another exchange (the
    code before read the stale reply as the Adam state and ended an interrupted run in an
    internal error, rc 1, instead of 'interrupted'); it stops the child, and the run resumes
    from its checkpoint."""
    from uavtl_cli.agents.policy_worker import PolicyProcessError

    w, _ = world
    agent = _filled_agent(w, "on")
    agent.learn()  # leaves the step's reply pending: the child is still working or has answered
    worker = agent.policy_worker
    assert worker.pending

    def interrupted_read():
        if consumed:
            os.read(worker.conn.fileno(), consumed)  # part of the reply is read
        raise KeyboardInterrupt  # then the signal lands

    worker._reply = interrupted_read
    with pytest.raises(KeyboardInterrupt):
        worker.settle()
    assert worker.out_of_step
    with pytest.raises(PolicyProcessError, match="interrupted"):
        worker.optimizer_state()
    proc = worker.proc
    agent.close()  # the training loop's cleanup: no exception, and the child is gone
    assert agent.policy_worker is None and proc.poll() is not None


def test_a_parent_gone_before_a_reply_ends_the_child_quietly():
    """The child's replies to a parent that closed the socket (interrupted mid-exchange) end
    its loop instead of printing a BrokenPipeError traceback."""
    from uavtl_cli.agents.policy_worker import _send_to_parent

    class GoneParent:
        def send_bytes(self, data):
            raise BrokenPipeError()

    class Parent:
        def __init__(self):
            self.sent = []

        def send_bytes(self, data):
            self.sent.append(data)

    assert _send_to_parent(GoneParent(), "done", 0.0) is False
    parent = Parent()
    assert _send_to_parent(parent, "done", 0.0) is True and len(parent.sent) == 1
