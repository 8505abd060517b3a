"""Networks (BN must not couple motors), curriculum, checkpoints and load_policy."""
import math

import pytest
import torch
from tensordict import TensorDict
from torch import nn

import mmtorchrl
from mmtorchrl import ConfigError
from mmtorchrl import names
from mmtorchrl.agents import Actor, Critic, DistanceCurriculum, NetConfig, load_policy, save_checkpoint
from mmtorchrl.agents.factories import make_actor_critic
from mmtorchrl.envs import MotorEnv


def _obs(n, W=30, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(n, 2, generator=g) * 10, (torch.rand(n, 1, W, W, generator=g) < 0.3).to(torch.uint8),
            torch.rand(n, 1, generator=g) * 5)


@pytest.mark.parametrize("motor,dims", [("full_control", 2), ("rotor", 1), ("translator", 1)])
@pytest.mark.parametrize("encoder", ["cnn", "cnn_small", "mlp", "mlp_sensor"])
def test_actor_outputs_only_the_motors_dims_within_bounds(motor, dims, encoder):
    net = NetConfig(motor, encoder=encoder, use_time=True)
    target, sensor, time = _obs(16)
    args = (target, sensor, time) if encoder != "mlp" else (target, time)
    a = Actor(net)(*args)
    assert a.shape == (16, dims)
    if encoder != "mlp":  # the sensor is an input: another image changes the action
        actor = Actor(net)
        assert not torch.allclose(actor(target, sensor, time), actor(target, 1 - sensor, time))
    lo = {"full_control": [-1, 0], "rotor": [-1], "translator": [0]}[motor]
    assert bool((a >= torch.tensor(lo)).all()) and bool((a <= 1).all())
    q = Critic(net)(*args, a)
    assert q.shape == (16, 1)


@pytest.mark.parametrize("motor", ["full_control", "rotor", "translator"])
@pytest.mark.parametrize("encoder", ["cnn", "cnn_small", "mlp", "mlp_sensor"])
def test_mirror_actor_is_equivariant(motor, encoder):
    """NetConfig.mirror (a policy exported with `ship --mirror`): the mirrored observation (lateral target
    negated, sensor columns reversed) gets the mirrored action (w' negated); without it a random network
    is not symmetric."""
    from mmtorchrl.agents.networks import mirror_action, mirror_observation  # noqa: F401 (re-exported)

    target, sensor, time = _obs(16)
    m_target, m_sensor = mirror_observation(target, sensor)
    assert torch.equal(m_target[:, 0], target[:, 0]) and torch.equal(m_target[:, 1], -target[:, 1])
    assert torch.equal(m_sensor[..., 0], sensor[..., -1])
    obs = (target, sensor, time) if encoder != "mlp" else (target, time)
    m_obs = (m_target, m_sensor, time) if encoder != "mlp" else (m_target, time)
    lo = {"full_control": [-1, 0], "rotor": [-1], "translator": [0]}[motor]
    for mirror in (True, False):
        torch.manual_seed(0)
        net = NetConfig(motor, encoder=encoder, use_time=True, mirror=mirror)
        actor = Actor(net).eval()
        with torch.no_grad():
            a, m_a = actor(*obs), actor(*m_obs)
        equivariant = torch.allclose(mirror_action(motor, m_a), a, atol=1e-6)
        assert a.shape == (16, net.action_dim)
        assert bool((a >= torch.tensor(lo)).all()) and bool((a <= 1).all())
        assert equivariant == mirror, (mirror, equivariant)


def test_batchnorm_does_not_couple_motors():
    net = NetConfig("full_control", encoder="cnn")
    actor, critic = make_actor_critic(net)
    target, sensor, _ = _obs(8)
    actor.train()  # even in train mode: collection/eval run without grad -> running statistics
    other = sensor.clone()
    other[1:] = 1 - other[1:]  # change every other motor's image
    with torch.no_grad():
        a = actor.module(target, sensor)
        b = actor.module(target, other)
    torch.testing.assert_close(a[0], b[0])
    # a gradient step (train mode, grad enabled) does use batch statistics: the motors couple there only
    a = actor.module(target, sensor)
    b = actor.module(target, other)
    assert not torch.allclose(a[0], b[0])
    # a plain BatchNorm in train mode would couple motors at collection time too
    bn = nn.BatchNorm2d(1).train()
    x = sensor.float()
    with torch.no_grad():
        assert not torch.allclose(bn(x)[0], bn(torch.cat([x[:1], 1 - x[1:]]))[0])


def test_target_networks_run_on_running_statistics():
    # the loss's target nets get detached parameters (requires_grad False): no batch statistics, no updates
    net = NetConfig("rotor", encoder="cnn")
    actor = Actor(net).train()
    for p in actor.parameters():
        p.requires_grad_(False)
    bn = actor.body.encoder.net[1]
    before = bn.running_mean.clone()
    target, sensor, _ = _obs(8)
    actor(target, sensor)
    assert torch.equal(before, bn.running_mean)


def test_curriculum_eq8_rises_from_Ts_to_Te():
    c = DistanceCurriculum(100.0, T_s=0.1, T_e=1.0, T_d=5000)
    assert math.isclose(c.distance(0), 10.0)
    assert math.isclose(c.distance(5000), 100 * (1 - 0.9 * math.exp(-1)))
    assert c.distance(10**7) == pytest.approx(100.0)
    ds = [c.distance(k) for k in range(0, 20000, 1000)]
    assert all(x < y for x, y in zip(ds, ds[1:]))
    env = MotorEnv("full_control", num_envs=2)
    assert c.advance(5000, env) == env.max_target_distance == c.distance(5000)
    assert DistanceCurriculum(100.0, enabled=False).distance(0) == 100.0
    with pytest.raises(ConfigError, match="curriculum"):
        DistanceCurriculum(100.0, T_d=0)


def _write_policy(path, motor="full_control", W=30, encoder="cnn"):
    net = NetConfig(motor, sensor_size=W, encoder=encoder)
    actor = Actor(net)
    meta = dict(motor=motor, R=1.0, world="free_space", task="navigation", W=W, lam=0.182)
    save_checkpoint(path, {"meta": meta, "net": net.to_dict(), "actor": actor.state_dict()})
    return actor


def test_load_policy_maps_env_tensordict_to_action(tmp_path):
    p = tmp_path / "checkpoints" / "last.pt"
    actor = _write_policy(p)
    assert not list(p.parent.glob(".*tmp*"))  # atomic write leaves no temporary file
    policy = mmtorchrl.load_policy(p)
    assert policy.meta["motor"] == "full_control" and set(policy.meta) >= {"motor", "R", "world", "task", "W", "lam"}
    env = MotorEnv("full_control", num_envs=5, world="square_channel")
    td = policy(env.reset())
    assert td["action"].shape == (5, 2)
    with torch.no_grad():
        ref = actor.eval()(td["target"], td["sensor"])
    torch.testing.assert_close(td["action"], ref)
    td = env.step(td)
    assert mmtorchrl.load_policy(tmp_path).meta == policy.meta  # a run dir works too
    assert isinstance(mmtorchrl.list_pretrained(), list)


def test_load_policy_rejects_other_motor_sensor_size_and_corrupt_files(tmp_path):
    p = tmp_path / "a.pt"
    _write_policy(p, motor="full_control", W=30)
    with pytest.raises(ConfigError, match="motor"):
        load_policy(p, env=MotorEnv("rotor", num_envs=2))
    policy = load_policy(p)
    with pytest.raises(ConfigError, match="sensor size"):
        policy(MotorEnv("full_control", num_envs=2, sensor_size=20).reset())
    env = MotorEnv("rotor", num_envs=2)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    with pytest.raises(ConfigError, match="motor"):
        policy(td)
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ConfigError, match="corrupt") as e:
        load_policy(bad)
    assert "\n" not in str(e.value)
    torch.save({"hello": 1}, tmp_path / "foreign.pt")
    with pytest.raises(ConfigError, match="not an mmtorchrl checkpoint"):
        load_policy(tmp_path / "foreign.pt")
    with pytest.raises(ConfigError, match="neither"):
        load_policy("no_such_policy_name")
    for name in ("x" * 300, "a\x00b"):  # names the OS cannot look up: the same one line, not an OSError
        with pytest.raises(ConfigError, match=r"^load_policy: .* is neither a checkpoint file nor a pretrained name"):
            load_policy(name)


def test_export_policy_writes_a_small_loadable_file_and_ship_cli(tmp_path, monkeypatch):
    from mmtorchrl.agents import checkpoint as ckmod
    from mmtorchrl.cli import ship

    src = tmp_path / "run" / "checkpoints" / "last.pt"
    actor = _write_policy(src)
    big = torch.load(src, weights_only=False)
    big["replay"] = torch.zeros(200_000)  # what a training checkpoint carries besides the actor
    torch.save(big, src)
    dest = ckmod.export_policy(src, tmp_path / "small.pt", extra={"name": "x"})
    assert dest.stat().st_size < src.stat().st_size - 700_000  # the 800 kB replay stayed behind
    small = ckmod.load_checkpoint(dest)
    assert "replay" not in small and small["name"] == "x" and small["source"].endswith("last.pt")
    env = MotorEnv("full_control", num_envs=3, world="square_channel")
    td = env.reset()
    torch.testing.assert_close(load_policy(dest)(td.clone())["action"], load_policy(src)(td.clone())["action"])
    monkeypatch.setattr(ship, "PRETRAINED_DIR", tmp_path / "pretrained")
    monkeypatch.setattr(ckmod, "PRETRAINED_DIR", tmp_path / "pretrained")
    monkeypatch.setattr(names, "PRETRAINED_DIR", tmp_path / "pretrained")
    assert ship.main([str(src), "my_policy"]) == 0
    assert names.list_pretrained() == ["my_policy"]
    assert load_policy("my_policy").meta["motor"] == "full_control"
    assert ship.main([str(src), "bad name!"]) == 2
    before = (tmp_path / "pretrained" / "my_policy.pt").read_bytes()
    other = tmp_path / "other" / "checkpoints" / "best.pt"
    _write_policy(other)
    assert ship.main([str(other), "my_policy"]) == 2  # never replaces a shipped policy silently
    assert (tmp_path / "pretrained" / "my_policy.pt").read_bytes() == before
    assert ship.main([str(other), "my_policy", "--force"]) == 0
    assert (tmp_path / "pretrained" / "my_policy.pt").read_bytes() != before
    assert ship.main([str(tmp_path / "missing.pt"), "other"]) == 2
    # --out an existing folder, or a file that cannot be opened: one line, nothing half-written left behind
    (tmp_path / "outdir").mkdir()
    assert ship.main([str(src), "x", "--out", str(tmp_path / "outdir"), "--force"]) == 2
    blocker = tmp_path / "blocker"
    blocker.write_text("a file where a folder should be")
    assert ship.main([str(src), "x", "--out", str(blocker / "x.pt")]) == 2
    assert [p.name for p in tmp_path.iterdir() if ".tmp" in p.name] == [] and not list((tmp_path / "outdir").iterdir())


def test_export_target_actor_and_mirror(tmp_path, monkeypatch):
    """ship --actor target exports the loss's target actor; --mirror the same weights, symmetrised."""
    from mmtorchrl.agents import checkpoint as ckmod
    from mmtorchrl.agents.networks import mirror_action, mirror_observation  # noqa: F401 (re-exported)
    from mmtorchrl.cli import ship

    src = tmp_path / "run" / "checkpoints" / "best.pt"
    online = _write_policy(src, motor="rotor", encoder="mlp")
    target = Actor(NetConfig("rotor", encoder="mlp"))  # other random weights
    ck = torch.load(src, weights_only=False)
    ck["loss"] = {f"target_actor_network_params.module.{k}": v for k, v in target.state_dict().items()}
    ck["loss"].update({f"actor_network_params.module.{k}": v for k, v in online.state_dict().items()})
    torch.save(ck, src)
    env = MotorEnv("rotor", num_envs=64)
    td = env.reset(TensorDict(pose=torch.zeros(64, 3), desired_goal=torch.randn(64, 2) * 20, batch_size=[64]))
    with torch.no_grad():
        ref_online, ref_target = online.eval()(td["target"]), target.eval()(td["target"])
        m_target, _ = mirror_observation(td["target"], None)
        ref_mirror = 0.5 * (ref_target + mirror_action("rotor", target(m_target)))
    monkeypatch.setattr(ship, "PRETRAINED_DIR", tmp_path / "pretrained")
    monkeypatch.setattr(ckmod, "PRETRAINED_DIR", tmp_path / "pretrained")
    monkeypatch.setattr(names, "PRETRAINED_DIR", tmp_path / "pretrained")
    exported = {}
    for name, args in [("on", []), ("tg", ["--actor", "target"]), ("tgm", ["--actor", "target", "--mirror"])]:
        assert ship.main([str(src), name, *args]) == 0
        exported[name] = tmp_path / "pretrained" / f"{name}.pt"
    actions = {k: load_policy(p)(td.clone())["action"] for k, p in exported.items()}
    torch.testing.assert_close(actions["on"], ref_online)
    torch.testing.assert_close(actions["tg"], ref_target)
    torch.testing.assert_close(actions["tgm"], ref_mirror)
    assert not torch.allclose(actions["tg"], actions["tgm"])
    assert ckmod.load_checkpoint(exported["tgm"])["export"] == {"actor": "target", "mirror": True}
    assert ckmod.load_checkpoint(exported["on"])["export"] == {"actor": "online", "mirror": False}
    out = tmp_path / "variants" / "v.pt"
    assert ship.main([str(src), "v", "--actor", "target", "--out", str(out)]) == 0 and out.is_file()
    assert ship.main([str(src), "v", "--out", str(out)]) == 2  # never replaces a file silently either
    assert "v" not in ckmod.list_pretrained()
    ck["config"] = {"ship": {"actor": "target", "mirror": True}}  # the recipe's ship node decides by default
    torch.save(ck, src)
    assert ship.main([str(src), "from_cfg"]) == 0 and ship.main([str(src), "no_mirror", "--no-mirror"]) == 0
    assert ckmod.load_checkpoint(tmp_path / "pretrained" / "from_cfg.pt")["export"] == {"actor": "target", "mirror": True}
    assert ckmod.load_checkpoint(tmp_path / "pretrained" / "no_mirror.pt")["export"] == {"actor": "target", "mirror": False}
    again = ckmod.export_policy(exported["on"], tmp_path / "again.pt", mirror=True)  # a policy file re-exported
    assert ckmod.load_checkpoint(again)["source"] == ckmod.load_checkpoint(exported["on"])["source"] == str(src.resolve())
    with pytest.raises(ConfigError, match="no target actor"):  # a policy file has no loss state
        ckmod.export_policy(exported["on"], tmp_path / "x.pt", actor="target")
    # an exported target actor re-exported (actor=None: the one it holds, or naming it) stays the target actor
    for kw in ({"actor": None}, {"actor": "target"}, {"actor": None, "mirror": True}):
        re = ckmod.load_checkpoint(ckmod.export_policy(exported["tg"], tmp_path / "re.pt", **kw))
        assert re["export"]["actor"] == "target" and all(torch.equal(re["actor"][k], v) for k, v in target.state_dict().items())
    with pytest.raises(ConfigError, match="holding the target actor only"):  # its online actor is not in it
        ckmod.export_policy(exported["tg"], tmp_path / "x.pt", actor="online")
    ck["best_actor"] = "target"  # train.eval.target_actor: the target actor won best.pt's evaluation
    torch.save(ck, src)
    assert ship.main([str(src), "best", "--actor", "best", "--no-mirror"]) == 0
    assert ckmod.load_checkpoint(tmp_path / "pretrained" / "best.pt")["export"] == {"actor": "target", "mirror": False}
    torch.testing.assert_close(load_policy(tmp_path / "pretrained" / "best.pt")(td.clone())["action"], ref_target)
    del ck["best_actor"]  # a run without it: best is the online actor
    torch.save(ck, src)
    assert ckmod.load_checkpoint(ckmod.export_policy(src, tmp_path / "b2.pt", actor="best"))["export"]["actor"] == "online"
    with pytest.raises(ConfigError, match="allowed: online, target, best"):
        ckmod.export_policy(src, tmp_path / "x.pt", actor="ema")


def test_best_checkpoint_rule_success_then_arrival_time():
    from mmtorchrl.agents.selection import ModelSelection

    t = ModelSelection(None)  # the rule and its trackers, without an evaluation set
    assert (t.best_success, t.best_arrival, t.best_return, t.best_actor, t.best_window) == (
        -1.0, float("inf"), -float("inf"), "online", -1.0)

    def step(success, arrival):
        better = t.is_better({"success_rate": success, "mean_arrival_time": arrival})
        if better:
            t.best_success, t.best_arrival = success, arrival
        return better

    assert step(0.0, float("nan"))      # first evaluation always counts, even with no arrival
    assert step(0.9, 4.0)
    assert not step(0.8, 1.0)           # fewer successes lose, however fast
    assert step(0.9, 3.5)               # same success, faster
    assert not step(0.9, 3.6)
    assert step(1.0, 6.0)

    # localization (no termination): the return (steps within the threshold) decides
    t.terminates = False
    assert t.is_better({"success_rate": 0.5, "mean_arrival_time": 9.0, "return": 40.0})
    t.best_return = 40.0
    assert not t.is_better({"success_rate": 1.0, "mean_arrival_time": 1.0, "return": 39.0})
    assert t.is_better({"success_rate": 0.0, "mean_arrival_time": 1.0, "return": 41.0})

    # train.eval.criterion=window (timed arrival): the in-window fraction first, then success, then arrival
    t.terminates = True
    t.criterion = "window"
    t.best_success, t.best_arrival, t.best_window = 0.99, 13.0, 0.12
    assert not t.is_better({"success_rate": 1.0, "mean_arrival_time": 10.0, "window_rate": 0.11})
    assert t.is_better({"success_rate": 0.9, "mean_arrival_time": 15.0, "window_rate": 0.13})
    assert t.is_better({"success_rate": 1.0, "mean_arrival_time": 15.0, "window_rate": 0.12})  # tie: success
    assert not t.is_better({"success_rate": 0.99, "mean_arrival_time": 14.0, "window_rate": 0.12})  # then arrival


def test_model_selection_evaluates_both_actors_and_keeps_the_winner():
    """ModelSelection.evaluate: the online actor's evaluation (eval/...) and, with target_actor, the
    loss's target actor loaded into a copy of the actor (eval_target/...); the better one becomes best
    (trackers, best_actor) only when it beats the best so far; the trackers round-trip a checkpoint."""
    from types import SimpleNamespace

    from mmtorchrl.agents.selection import ModelSelection

    actor = torch.nn.Linear(2, 1)
    target = {"weight": torch.full((1, 2), 7.0), "bias": torch.zeros(1)}
    loss = SimpleNamespace(state_dict=lambda: {f"target_actor_network_params.module.{k}": v for k, v in target.items()})
    runs = []

    class Fixed:  # the evaluation of an actor: success 0.5, or 0.75 for the one with the target weights
        def run(self, policy):
            runs.append(policy)
            good = bool((getattr(policy, "module", policy).weight == 7.0).all())
            return {"success_rate": 0.75 if good else 0.5, "return": 1.0, "mean_arrival_time": 3.0}

    wrapped = SimpleNamespace(module=actor)
    sel = ModelSelection(Fixed(), wrapped, target_actor=True)
    assert sel.target_actor is not wrapped and sel.target_actor.module is not actor  # a copy
    rec, best = sel.evaluate(actor, loss)
    assert best and rec["eval/success_rate"] == 0.5 and rec["eval_target/success_rate"] == 0.75
    assert (sel.best_actor, sel.best_success, sel.best_arrival) == ("target", 0.75, 3.0)
    assert runs[0] is actor and runs[1] is sel.target_actor
    target["weight"] = torch.zeros(1, 2)  # now neither actor beats 0.75: nothing changes
    rec, best = sel.evaluate(actor, loss)
    assert not best and rec["eval_target/success_rate"] == 0.5 and sel.best_success == 0.75
    again = ModelSelection(None)
    again.load_state_dict(sel.state_dict())
    assert again.state_dict() == sel.state_dict() == {"best_success": 0.75, "best_arrival": 3.0, "best_return": 1.0,
                                                      "best_actor": "target", "best_window": -1.0}


def test_policy_specs_the_os_cannot_look_up_are_one_line():
    """evaluate.py's and train.py's torch-free check of a policy spec answers a name over 255 bytes or with a NUL
    byte like any unknown name, naming the field."""
    from mmtorchrl.names import check_policy_spec

    for spec in ("x" * 300, "a\x00b", "x" * 10_000):
        with pytest.raises(ConfigError, match=r"^policies\[2\]: .* is neither a checkpoint file or run dir nor a "
                                              r"shipped policy") as err:
            check_policy_spec(spec, "policies[2]")
        allowed = ", ".join(mmtorchrl.list_pretrained())  # the message lists the shipped names
        assert "\n" not in str(err.value) and len(str(err.value)) < 300 + len(allowed)  # the name cut short
