"""drape batch: shot lists, the task graph, tasks that resume and never pass for done when
killed, and the engines (a local Dask cluster of worker processes, one of them killed; the
OpenJD templates run by openjd-cli; Flamenco's job type compiled in node), all on loopback."""
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import drape
from drape import procedural
from drape.atomic import PARTIAL
from drape.farm import plan as farm_plan
from drape.farm import shots, tasks

ROOT = Path(__file__).resolve().parents[2]
AVATAR = ROOT / "examples" / "drape-avatar.glb"
EXAMPLE = ROOT / "examples" / "drape-example.glb"  # dynamics only: no decoder
SEEDED_SHOTS = 6


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("farm")
    drape.write_bvh(folder / "walk.bvh", procedural.walk_turn_stop())
    return folder


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def batch_list(folder: Path, out: str, broken: bool = True) -> Path:
    """6 shots x 2 seeds, each 12 frames in render chunks of 6 (the first also a GIF), and
    (broken) one bad entry."""
    entries = [f"""
[[shots]]
name = "shot{k}"
frames = [{4 * k}, {4 * k + 11}]
seeds = 2
stiffness = {1 + 0.25 * k}
""" + ('animation = "gif"\n' if k == 0 else "") for k in range(SEEDED_SHOTS)]
    bad = '\n[[shots]]\nname = "broken"\nmotion = "missing.bvh"\n' if broken else ""
    return write(folder, f"{out}.toml", f"""out = "{out}"
chunk = 6
checkpoint = 5

[defaults]
avatar = "{AVATAR}"
motion = "walk.bvh"
resolution = [64, 64]
""" + "".join(entries) + bad)


def outputs_of(out: Path) -> dict:
    """Every output's content by path relative to `out`: arrays for latents, bytes for frames."""
    found = {}
    for path in sorted(out.rglob("*")):
        # A killed worker may leave its temporary file (atomic.PARTIAL in the name) behind: not an output.
        if path.is_file() and not path.name.startswith(".done-") and PARTIAL not in path.name:
            key = str(path.relative_to(out))
            if path.suffix == ".npz":
                with np.load(path) as data:
                    found[key] = {k: data[k].tobytes() for k in ("z", "v", "first_frame")}
            else:
                found[key] = path.read_bytes()
    return found


def serial_run(listing_path: Path) -> dict:
    plan = farm_plan.make_plan(shots.load(listing_path))
    for task in plan.tasks:
        tasks.run(plan, task, threads=1)
    return outputs_of(plan.listing.out)


@pytest.mark.parametrize("entry, message", [
    ('name = "a"\nstiffnes = 1.0', "unknown key(s) stiffnes"),
    ('name = "a b"', "name must be"),
    ('name = "a"\nmotion = "nowhere.bvh"', "motion 'nowhere.bvh': no such file"),
    ('name = "a"\nmotion = "walk.glb"', "expected a .bvh file"),
    ('name = "a"\nframes = [9, 3]', "frames must be [first, last]"),
    ('name = "a"\nframes = [0, 2.5]', "frames must be [first, last]"),
    ('name = "a"\ndamping = -1', "damping must be a finite number >= 0"),
    ('name = "a"\nstiffness = nan', "stiffness must be a finite number >= 0"),
    ('name = "a"\nseeds = 0', "seeds must be a count K"),
    ('name = "a"\nseeds = [1, 1]', "seeds must be"),
    ('name = "a"\nseeds = 2\ninit = "rest"', "not both"),
    ('name = "a"\ninit = "warm"', "init must be rest, bank:N or seed:N"),
    ('name = "a"\nresolution = [4, 4]', "resolution must be"),
    ('name = "a"\nsamples = 9', "samples must be 1-4"),
    ('name = "a"\nblend = "shot.blend"\navatar = "other.glb"', "not both"),
    ('name = "a"\nblend = "shot.blend"\ncamera = "orbit"', "camera: not for a .blend shot"),
    ('name = "GOOD"', "used by an earlier shot (names are compared ignoring case)"),
    ('name = "a"\ninit = "seed:\u0663"', "init must be rest, bank:N or seed:N"),
    ('name = "a"\ncamera = "nowhere.json"', "camera 'nowhere.json': no such file"),
    ('name = "a"\nanimation = "avi"', "animation must be gif or mp4"),
    ('name = "a"\nanimation = "gif"\nrender = false', "it needs render = true"),
    ('name = "a"\nanimation = "gif"\nformat = "exr"', "made of PNG frames"),
])
def test_a_bad_shot_fails_alone_with_its_reason(folder, entry, message):
    path = write(folder, "bad.toml", f"""[defaults]
avatar = "{AVATAR}"
motion = "walk.bvh"

[[shots]]
name = "good"

[[shots]]
{entry}
""")
    listing = shots.load(path)
    assert [s.name for s in listing.shots] == ["good"]
    (label, error), = listing.errors.items()
    assert message in error, error


@pytest.mark.parametrize("text, message", [
    ("shots = [", "not valid TOML"),
    ("out = 'x'", "no shots"),
    ("chunk = 0\n[[shots]]\nname = 'a'", "'chunk' must be a whole number"),
    ("outs = 'x'\n[[shots]]\nname = 'a'", "unknown key(s) outs"),
])
def test_a_broken_shot_list_is_one_clear_error(folder, text, message):
    with pytest.raises(drape.DrapeError, match=message.replace("(", r"\(").replace(")", r"\)")):
        shots.load(write(folder, "broken.toml", text))
    with pytest.raises(drape.DrapeError, match="cannot read the shot list"):
        shots.load(folder / "absent.toml")
    with pytest.raises(drape.DrapeError, match="a table"):
        shots.load(write(folder, "list.json", "[1, 2]"))
    latin1 = folder / "latin1.toml"
    latin1.write_bytes('[[shots]]\nname = "caf\u00e9"\n'.encode("latin-1"))
    with pytest.raises(drape.DrapeError, match="not UTF-8 text"):
        shots.load(latin1)


def test_json_and_toml_shot_lists_plan_the_same_tasks(folder):
    entry = {"name": "a", "avatar": str(AVATAR), "motion": "walk.bvh", "frames": [0, 9], "seeds": [3, 5]}
    toml = write(folder, "same.toml", f'chunk = 4\n[[shots]]\nname = "a"\navatar = "{AVATAR}"\nmotion = "walk.bvh"\n'
                                     f'frames = [0, 9]\nseeds = [3, 5]\n')
    as_json = write(folder, "same.json", json.dumps({"chunk": 4, "shots": [entry]}))
    a, b = (farm_plan.make_plan(shots.load(p)) for p in (toml, as_json))
    assert [t.id for t in a.tasks] == [t.id for t in b.tasks] == [
        "bake:a:seed3", "render:a:seed3:0-3", "render:a:seed3:4-7", "render:a:seed3:8-9",
        "bake:a:seed5", "render:a:seed5:0-3", "render:a:seed5:4-7", "render:a:seed5:8-9"]
    assert all(t.after == (f"bake:a:{t.variant.name}",) for t in a.tasks if t.kind == "render")
    assert a.tasks[0].variant.init == "seed:3"


def test_the_plan_checks_frames_against_the_motion_and_the_avatar(folder):
    frames = farm_plan.make_plan(shots.load(write(folder, "whole.toml", f"""[[shots]]
name = "whole"
avatar = "{AVATAR}"
motion = "walk.bvh"
[[shots]]
name = "long"
avatar = "{AVATAR}"
motion = "walk.bvh"
frames = [0, 100000]
[[shots]]
name = "nodecoder"
avatar = "{EXAMPLE}"
motion = "walk.bvh"
[[shots]]
name = "bakeonly"
avatar = "{EXAMPLE}"
motion = "walk.bvh"
render = false
""")))
    count = farm_plan.shot_motion(frames.listing.shots[0]).frames
    assert frames.tasks[0].frames == (0, count - 1)
    assert f"the motion has {count} frames" in frames.errors["long"]
    assert "holds no decoder" in frames.errors["nodecoder"]
    assert [t.id for t in frames.tasks if t.shot.name == "bakeonly"] == ["bake:bakeonly:rest"]


def test_a_killed_bake_resumes_from_its_checkpoint_exactly(folder, monkeypatch):
    path = write(folder, "resume.toml", f"""out = "resume-out"
checkpoint = 7
[[shots]]
name = "a"
avatar = "{AVATAR}"
motion = "walk.bvh"
frames = [3, 40]
seeds = [2]
stiffness = 1.5
""")
    plan = farm_plan.make_plan(shots.load(path))
    bake = plan.tasks[0]
    saved = []
    real_save = tasks._save_latents

    def dies_after_two_checkpoints(target, *args):
        if target.name == tasks.CHECKPOINT and len(saved) == 2:
            raise OSError("killed")
        saved.append(len(args[0]))
        real_save(target, *args)

    monkeypatch.setattr(tasks, "_save_latents", dies_after_two_checkpoints)
    with pytest.raises(drape.DrapeError, match="bake:a:seed2: killed"):
        tasks.run(plan, bake)
    assert saved == [7, 14] and not tasks.is_done(plan, bake)
    assert not (plan.folder(bake) / tasks.LATENTS).exists()
    monkeypatch.setattr(tasks, "_save_latents", real_save)
    resumed = []
    real_rollout = drape.avatar.Dynamics.rollout
    monkeypatch.setattr(drape.avatar.Dynamics, "rollout",
                        lambda self, **kw: resumed.append(len(kw["features"])) or real_rollout(self, **kw))
    result = tasks.run(plan, bake)
    assert result["status"] == "done" and result["note"] == "resumed the bake at frame 16", result  # 3 + 14 - 1
    assert resumed[0] == 8  # it started at the checkpoint's last state, not from the start
    assert tasks.run(plan, bake)["status"] == "skipped"
    with np.load(plan.folder(bake) / tasks.LATENTS) as data:
        z = data["z"]
    avatar = drape.load(AVATAR)
    full = avatar.dynamics.rollout(features=avatar.dynamics.features(farm_plan.shot_motion(bake.shot))[3:41],
                                   init="seed:2", stiffness=1.5)
    np.testing.assert_array_equal(z, full.z)
    assert not (plan.folder(bake) / tasks.CHECKPOINT).exists()


def test_a_render_chunk_killed_halfway_is_not_done_and_changed_settings_redo_it(folder, monkeypatch):
    path = write(folder, "killed.toml", f"""out = "killed-out"
chunk = 4
[[shots]]
name = "a"
avatar = "{AVATAR}"
motion = "walk.bvh"
frames = [0, 3]
resolution = [48, 48]
""")
    plan = farm_plan.make_plan(shots.load(path))
    bake, render = plan.tasks
    with pytest.raises(drape.DrapeError, match="its bake bake:a:rest has not finished"):
        tasks.run(plan, render)
    tasks.run(plan, bake)
    import drape.render_avatar as render_avatar
    real_write, written = render_avatar.write_image, []

    def dies_on_the_third_frame(target, image):
        if len(written) == 2:
            raise OSError("killed")
        written.append(target)
        real_write(target, image)

    monkeypatch.setattr(render_avatar, "write_image", dies_on_the_third_frame)
    with pytest.raises(drape.DrapeError, match="killed"):
        tasks.run(plan, render)
    frames = plan.folder(render) / "frames"
    assert sorted(p.name for p in frames.iterdir()) == ["frame_0000.png", "frame_0001.png"]  # no partial files
    assert not tasks.is_done(plan, render)
    monkeypatch.setattr(render_avatar, "write_image", real_write)
    assert tasks.run(plan, render)["status"] == "done" and tasks.run(plan, render)["status"] == "skipped"
    # A changed gain makes the bake and its frames stale: both run again.
    original = path.read_text()
    path.write_text(original.replace('frames = [0, 3]', 'frames = [0, 3]\nstiffness = 2.0'))
    changed = farm_plan.make_plan(shots.load(path))
    assert not tasks.is_done(changed, changed.tasks[0]) and not tasks.is_done(changed, changed.tasks[1])
    # Remade with the new gain and killed after a frame, then the gain put back: the chunk's
    # frames are a mix, and the old marker must not pass them for done.
    tasks.run(changed, changed.tasks[0])
    written.clear()
    monkeypatch.setattr(render_avatar, "write_image", lambda target, image: (written.append(1), real_write(target, image))
                        if not written else (_ for _ in ()).throw(OSError("killed")))
    with pytest.raises(drape.DrapeError, match="killed"):
        tasks.run(changed, changed.tasks[1])
    monkeypatch.setattr(render_avatar, "write_image", real_write)
    path.write_text(original)
    assert not tasks.is_done(plan, render)
    # A damaged bake output is not done (and no error): the bake runs again.
    latents = plan.folder(bake) / tasks.LATENTS
    latents.write_bytes(latents.read_bytes()[:100])
    assert not tasks.is_done(plan, bake) and tasks.run(plan, bake)["status"] == "done"


def _kill_a_worker_mid_task(client, killed: list, stop: threading.Event):
    """Kills (SIGKILL) the first worker seen processing a render task."""
    while not stop.is_set():
        for address, keys in client.processing().items():
            if any(str(k).startswith("render:") for k in keys):
                pid = client.run(os.getpid, workers=[address])[address]
                os.kill(pid, signal.SIGKILL)
                killed.append((address, pid, list(keys)))
                return
        time.sleep(0.02)


def test_a_dask_cluster_bakes_and_renders_with_a_worker_killed_and_a_broken_shot(folder):
    from distributed import Client, LocalCluster

    from drape.farm import dask_engine
    expected = serial_run(batch_list(folder, "serial", broken=False))
    assert len([k for k in expected if k.endswith("latents.npz")]) == 2 * SEEDED_SHOTS
    assert len([k for k in expected if k.endswith(".png")]) == 2 * SEEDED_SHOTS * 12
    assert sorted(k for k in expected if k.endswith(".gif")) == ["shot0/seed0/shot0-seed0.gif",
                                                                 "shot0/seed1/shot0-seed1.gif"]

    plan = farm_plan.make_plan(shots.load(batch_list(folder, "cluster")))
    assert list(plan.errors) == ["broken"]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        killed, stop = [], threading.Event()
        killer = threading.Thread(target=_kill_a_worker_mid_task, args=(client, killed, stop))
        killer.start()
        lines = []
        summary = dask_engine.run(plan, cluster.scheduler_address, progress=lines.append)
        stop.set()
        killer.join()
    assert killed, "no worker was seen processing a render task"
    # A task whose result died with its worker runs again and finds its outputs done.
    assert summary["failed"] == {} and summary["done"] + summary["skipped"] == len(plan.tasks), summary
    assert any("tasks" in line and "ETA" in line for line in lines)
    assert outputs_of(plan.listing.out) == expected
    again = dask_engine.run(plan, workers=1, progress=lambda line: None)  # a local cluster of its own
    assert again["skipped"] == len(plan.tasks) and again["done"] == 0


def test_a_task_that_fails_is_tried_again_on_the_other_worker_and_fails_alone(folder):
    from drape.farm import dask_engine
    write(folder, "broken-camera.json", '{"K": "not a matrix"}')  # passes the shot list, fails the render
    plan = farm_plan.make_plan(shots.load(write(folder, "retry.toml", f"""out = "retry-out"
chunk = 4
[defaults]
avatar = "{AVATAR}"
motion = "walk.bvh"
frames = [0, 3]
resolution = [32, 32]
[[shots]]
name = "good"
[[shots]]
name = "badcamera"
camera = "broken-camera.json"
[[shots]]
name = "badbank"
init = "bank:999"
animation = "gif"
""")))
    lines = []
    summary = dask_engine.run(plan, workers=2, retries=1, progress=lines.append)
    # A failed bake fails what waits on it, through its renders to the animation, each counted once.
    assert summary["failed"]["bake:badbank:bank999"].endswith("(the bank has 32 rows)") or \
        "latent bank row 999 does not exist" in summary["failed"]["bake:badbank:bank999"], summary["failed"]
    assert summary["failed"]["render:badbank:bank999:0-3"] == "render:badbank:bank999:0-3: not run, bake:badbank:bank999 failed"
    assert summary["failed"]["animate:badbank:bank999"].endswith("not run, render:badbank:bank999:0-3 failed")
    assert sorted(summary["failed"]) == ["animate:badbank:bank999", "bake:badbank:bank999",
                                         "render:badbank:bank999:0-3", "render:badcamera:rest:0-3"]
    assert summary["retried"] == 2 and f"{len(plan.tasks)}/{len(plan.tasks)} tasks" in lines[-1]
    assert "a camera needs K, world_to_camera" in summary["failed"]["render:badcamera:rest:0-3"]
    tried = summary["failed_on"]["render:badcamera:rest:0-3"]
    assert len(tried) == 2 and tried[0] != tried[1], tried  # the second try went to the other worker
    assert summary["done"] == 3


def test_the_cli_batch_fails_the_broken_shot_alone_and_reruns_skip(folder):
    listing = batch_list(folder, "cli")
    plan = farm_plan.make_plan(shots.load(listing))
    listing.write_text(listing.read_text().replace("seeds = 2", "seeds = 1"))  # a quicker list of the same shape
    command = [sys.executable, "-m", "drape", "batch", str(listing), "--workers", "2"]
    r = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 1, r.stderr[-3000:]
    assert "drape: error: shot broken: motion 'missing.bvh': no such file" in r.stderr
    count = SEEDED_SHOTS * 3 + 1  # a bake and 2 render chunks a shot, and shot0's GIF
    assert f"{count} tasks done, 0 skipped" in r.stdout, r.stdout + r.stderr[-2000:]
    r = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert f"0 tasks done, {count} skipped" in r.stdout, r.stdout
    r = subprocess.run([sys.executable, "-m", "drape", "batch", str(listing), "--plan"], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 1 and r.stdout.count("(done)") == count and "broken: motion" in r.stdout
    r = subprocess.run([sys.executable, "-m", "drape", "batch", str(listing), "--task", "bake:shot0:seed7"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 1 and "no task 'bake:shot0:seed7'" in r.stderr, r.stderr
    r = subprocess.run([sys.executable, "-m", "drape", "batch", str(listing), "--task", "bake:broken:rest"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 1 and "shot broken: motion 'missing.bvh': no such file" in r.stderr, r.stderr
    r = subprocess.run([sys.executable, "-m", "drape", "batch", str(listing), "--scheduler", "nonsense"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 1 and "--scheduler nonsense:" in r.stderr and "tcp://HOST:PORT" in r.stderr, r.stderr
    # The one-seed list's tasks are named as the two-seed plan of the same list named them.
    assert {t.id for t in farm_plan.make_plan(shots.load(listing)).tasks} < {t.id for t in plan.tasks}


def test_openjd_templates_run_with_openjd_cli_and_give_the_same_outputs(folder):
    openjd = Path(sys.executable).with_name("openjd")
    expected = serial_run(batch_list(folder, "serial-jd", broken=False))
    listing = batch_list(folder, "openjd")
    r = subprocess.run([sys.executable, "-m", "drape", "batch", str(listing), "--openjd", str(folder / "jobs")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 1 and "shot broken" in r.stderr  # written for the shots that can run, and said so
    template, params = folder / "jobs" / "openjd.job.json", folder / "jobs" / "openjd.params.json"
    check = subprocess.run([str(openjd), "check", str(template)], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    steps = [s["name"] for s in json.loads(template.read_text())["steps"]]
    assert steps == ["bake-shot0", "render-shot0", "animate-shot0"] + [
        f"{kind}-shot{k}" for k in range(1, SEEDED_SHOTS) for kind in ("bake", "render")]
    for k in range(SEEDED_SHOTS):
        last = "animate" if k == 0 else "render"
        run = subprocess.run([str(openjd), "run", str(template), "-p", f"file://{params}", "--step", f"{last}-shot{k}",
                              "--run-dependencies"], capture_output=True, text=True, timeout=600)
        assert run.returncode == 0 and "Session ended successfully" in run.stdout, (run.stdout + run.stderr)[-3000:]
    assert outputs_of(folder / "openjd") == {k.replace("serial-jd", "openjd"): v for k, v in expected.items()}


NODE_HARNESS = """
const fs = require("fs"), vm = require("vm");
const made = [];
const author = {
  Task: (name, type) => ({ name, type, commands: [], after: [],
    addCommand(c) { this.commands.push(c); }, addDependency(t) { this.after.push(t.name); } }),
  Command: (name, params) => ({ name, params }),
};
const context = vm.createContext({ author, print: console.log });
vm.runInContext(fs.readFileSync(process.argv[2], "utf8") + "\\nthis.compileJob = compileJob; this.JOB_TYPE = JOB_TYPE;",
                context);
const submitted = JSON.parse(fs.readFileSync(process.argv[3], "utf8"));
try {
  context.compileJob({ settings: submitted.settings, addTask: (t) => made.push(t) });
} catch (e) {
  console.log(JSON.stringify({ error: String(e) }));
  process.exit(0);
}
console.log(JSON.stringify({ keys: context.JOB_TYPE.settings.map((s) => s.key),
                             tasks: made.map((t) => ({ id: t.name, type: t.type, after: t.after,
                                                       command: t.commands.map((c) => [c.name, c.params]) })) }));
"""


def test_the_flamenco_job_type_compiles_the_plan_in_node(folder):
    node = shutil.which("node") or shutil.which("nodejs")
    if node is None:
        pytest.skip("node is installed by make (Debian's nodejs)")
    from drape.farm import flamenco
    listing = batch_list(folder, "flamenco")
    job = folder / "flamenco-job.json"
    r = subprocess.run([sys.executable, "-m", "drape", "batch", str(listing), "--flamenco-job", str(job)],
                       capture_output=True, text=True, cwd=ROOT)
    assert job.exists() and r.returncode == 1  # the broken shot is left out, and said so
    harness = write(folder, "harness.js", NODE_HARNESS)
    result = json.loads(subprocess.run([node, str(harness), str(flamenco.JOB_TYPE_SCRIPT), str(job)],
                                       capture_output=True, text=True, check=True).stdout)
    assert result["keys"] == list(json.loads(job.read_text())["settings"])
    plan = farm_plan.make_plan(shots.load(listing))
    assert [(t["id"], t["after"]) for t in result["tasks"]] == [(t.id, list(t.after)) for t in plan.tasks]
    assert result["tasks"][1]["command"] == [["exec", {"exe": sys.executable,
                                                       "args": ["-m", "drape", "batch", str(listing), "--task",
                                                                plan.tasks[1].id]}]]
    broken = json.loads(job.read_text())
    broken["settings"]["plan"] = "{not json"
    job.write_text(json.dumps(broken))
    result = json.loads(subprocess.run([node, str(harness), str(flamenco.JOB_TYPE_SCRIPT), str(job)],
                                       capture_output=True, text=True, check=True).stdout)
    assert "the job's plan is not JSON" in result["error"]


def test_the_readmes_farm_commands_run_as_written():
    import re
    body = (ROOT / "README.md").read_text().split("## Farm batches\n", 1)[1].split("\n## ", 1)[0]
    commands = [c.strip() for c in re.findall(r"```sh\n(.*?)```", body, re.S)[0].splitlines() if c.strip()]
    assert len(commands) == 6, commands
    for stale in ("build/shots-out", "build/jobs"):
        shutil.rmtree(ROOT / stale, ignore_errors=True)
    runs = []
    for command in commands:
        r = subprocess.run(command, shell=True, cwd=ROOT, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, (command, r.stdout[-2000:], r.stderr[-2000:])
        runs.append(r.stdout)
    assert "render:salsa:rest:54-77" in runs[0]
    assert "3 skipped (already done)" in runs[3]  # what openjd run made for salsa
    out = ROOT / "build" / "shots-out"
    assert len(list((out / "walk" / "seed1" / "frames").glob("frame_*.png"))) == 48
    assert (out / "hop_latents" / "rest" / "latents.npz").exists() and not (out / "hop_latents" / "rest" / "frames").exists()
    assert (ROOT / "build" / "shots-sheet.png").stat().st_size > 10000
    assert json.loads((ROOT / "build" / "shots-flamenco.json").read_text())["type"] == "drape-batch"


def test_bench_batch_prints_json():
    r = subprocess.run([sys.executable, "-m", "drape", "bench", "batch", "--quick"], capture_output=True, text=True,
                       timeout=900, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    result = json.loads(r.stdout)
    assert set(result["runs"]) == {"1", "2"} and result["runs"]["2"]["tasks"] == 4 * 4
    assert all(run["overhead_per_task_ms"] < run["mean_task_ms"] for run in result["runs"].values())
    assert result["process_per_task_overhead_ms"] > 0


def test_openjd_steps_hold_at_most_1024_tasks(folder):
    from drape.farm import openjd
    listing = shots.load(write(folder, "many.toml", f"""chunk = 1
[[shots]]
name = "a"
avatar = "{AVATAR}"
motion = "walk.bvh"
frames = [0, 379]
seeds = 3
animation = "gif"
"""))
    plan = farm_plan.make_plan(listing)
    assert not plan.errors
    template, _ = openjd.write(plan, folder / "many-jobs")  # validated by openjd-model as it is written
    steps = {s["name"]: s for s in json.loads(template.read_text())["steps"]}
    assert list(steps) == ["bake-a", "render-a", "render-a-2", "animate-a"]
    assert [len(steps[n]["parameterSpace"]["taskParameterDefinitions"][0]["range"]) for n in steps] == [3, 1024, 116, 3]
    assert steps["animate-a"]["dependencies"] == [{"dependsOn": "render-a"}, {"dependsOn": "render-a-2"}]


def test_a_retry_held_to_workers_that_all_left_goes_to_any_worker(folder):
    """A retry goes only to workers it has not failed on; if those all leave (a restarted worker
    returns under a new address), the driver sends it again unrestricted instead of waiting."""
    from drape.farm import dask_engine

    class Future:
        def __init__(self, key, placement):
            self.key, self.placement, self.cancelled = key, placement, False

        def done(self):
            return False

        def cancel(self):
            self.cancelled = True

    class Client:
        workers = {"tcp://a": {}, "tcp://b": {}}
        submitted = []

        def scheduler_info(self):
            return {"workers": dict(self.workers)}

        def submit(self, fn, shots, task_id, threads, key, pure, **placement):
            self.submitted.append(Future(key, placement))
            return self.submitted[-1]

    plan = farm_plan.make_plan(shots.load(write(folder, "stranded.toml", f"""[[shots]]
name = "a"
avatar = "{AVATAR}"
motion = "walk.bvh"
frames = [0, 3]
render = false
""")))
    client = Client()
    batch = dask_engine._Batch(plan, client, 1, 2, lambda line: None)
    batch.submit("bake:a:rest")
    batch.handle({"id": "bake:a:rest", "status": "failed", "error": "x", "worker": "tcp://a"})
    retry = client.submitted[-1]
    assert retry.placement == {"workers": ["tcp://b"]} and batch.summary["retried"] == 1
    batch.free_stranded()
    assert not retry.cancelled  # b is still there
    client.workers = {"tcp://a": {}, "tcp://c": {}}  # b restarted as c
    batch.free_stranded()
    assert retry.cancelled and client.submitted[-1].placement == {} and batch.attempts["bake:a:rest"] == 2
    assert client.submitted[-1] in batch.running and retry not in batch.running
