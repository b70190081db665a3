"""`hopper plan --terrain` and `hopper terrains`: a plan on a preset prints its footholds per step, each on the
terrain's ground where the reference path puts it; a terrain from a file; the mistakes named by their flag; an
execution's failures by reason and its animation over the terrain (--animate)."""

import json
import re

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image, ImageSequence

from service.cli import cli
from service.figures.terrain_plan_figure import GROUND
from tests.fitted import fitted_sqlite_store
from workers.model import make_propagator, terrain_courses
from workers.model.terrain_step import TerrainPropagator


@pytest.fixture
def run():
    runner = CliRunner()
    return lambda *args: runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    return f"sqlite:///{fitted_sqlite_store(tmp_path_factory.mktemp('terrain-cli'))}"


def test_plan_on_stairs_prints_footholds_that_are_on_the_ground(db, run):
    res = run("plan", "--terrain", "stairs", "--from", "0,2,1.3", "--to", "3,1.3", "--goal-x", "5", "--db", db,
              "--json")
    assert res.exit_code == 0, res.output
    plan = json.loads(res.stdout)
    assert plan["found"] and plan["verification"]["verified"] and plan["goal_x"] == 5.0
    stairs = terrain_courses.PRESETS["stairs"]
    ref = TerrainPropagator(make_propagator("reference"), stairs)
    for s in plan["steps"]:
        out = ref.propagate(s["state"], s["control"])
        assert out.foothold == pytest.approx(s["foothold"], abs=1e-6) and stairs.height_at(s["foothold"][0]) == \
            s["foothold"][1]
    table = run("plan", "--terrain", "stairs", "--from", "0,2,1.3", "--to", "3,1.3", "--goal-x", "5", "--db", db)
    assert table.exit_code == 0 and "foothold x, h" in table.output and "verified" in table.output
    # trial defect (issue 32): a found plan's text gave no planning budget (its JSON's planning_budget_ms)
    assert plan["planning_budget_ms"] is not None
    assert re.search(r"found, [0-9]+ steps.* [0-9.]+ ms of a 1[78][0-9]{2} ms planning budget",
                     " ".join(table.output.split())), table.output
    first = plan["steps"][0]["foothold"]
    assert f"({first[0]:.3f}, {first[1]:.3f})" in table.output
    listed = run("terrains", "list", "--db", db, "--json")
    assert [t["name"] for t in json.loads(listed.stdout)["items"]] == ["flat", "stairs"]
    second = json.loads(run("terrains", "list", "--offset", "1", "--limit", "1", "--db", db, "--json").stdout)
    assert [t["name"] for t in second["items"]] == ["stairs"] and second["total"] == 2
    shown = run("terrains", "list", "--limit", "1", "--db", db)
    assert shown.exit_code == 0 and "terrains (1 of 2;" in shown.output and "stairs" not in shown.output.split("\n", 2)[2]
    bad = run("terrains", "list", "--limit", "0", "--db", db)
    assert bad.exit_code != 0 and "--limit" in bad.output


def test_a_terrain_from_a_file_and_the_mistakes(db, run, tmp_path):
    path = tmp_path / "step.json"
    path.write_text(json.dumps({"segments": [[-3, 1.0, 0.0], [1.0, 30, 0.1]]}))
    res = run("plan", "--terrain", path, "--from", "0,2,1.3", "--to", "3,1.3", "--goal-x", "3", "--db", db, "--json")
    assert res.exit_code == 0 and json.loads(res.stdout)["found"], res.output
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([[0, 2, 0], [1, 3, 0]]))
    for args, phrase in [(("--terrain", bad, "--from", "0,2,1.3"), "overlaps segments[0]"),
                         (("--terrain", "stairs", "--from", "2,1.3"), "--from must be three numbers X,XDOT,Y"),
                         (("--terrain", "stairs", "--from", "0,2,1.3", "--goal-x", "-1"), "--goal-x: -1 m lies behind"),
                         (("--terrain", "nowhere", "--from", "0,2,1.3"), "no terrain named 'nowhere'"),
                         (("--from", "2,1.3", "--goal-x", "3"), "--goal-x: a goal position needs a terrain (--terrain)"),
                         (("--terrain", "stairs", "--from", "0,2,5"), "--from: relative to the ground under it"),
                         (("--terrain", "999", "--from", "0,2,1.3"), "(hopper terrains list lists them)"),
                         (("--from", "2,1.3", "--planner", "rrt", "--objective", "steps"),
                          "--objective: objective is an option of the sst planner"),
                         (("--from", "2,1.3", "--planner", "rrt", "--margin"),
                          "--margin: margin is an option of the sst planner (rrt-robust keeps its margin always)")]:
        out = run("plan", *args, "--to", "3,1.3", "--db", db)
        assert out.exit_code == 2 and phrase in out.output and "Traceback" not in out.output, (args, out.output)
    added = run("terrains", "add", "--generate", "stones", "--option", "gap=0.2", "--seed", "4", "--name", "s4",
                "--db", db, "--json")
    t = json.loads(added.stdout)
    assert added.exit_code == 0 and t["kind"] == "stones" and t["options"] == {"seed": 4, "gap": 0.2}
    shown = run("terrains", "show", t["id"], "--db", db)
    assert shown.exit_code == 0 and "s4" in shown.output
    assert run("terrains", "show", "s4", "--db", db).output == shown.output  # by its name
    missing = run("terrains", "show", "stepgap", "--db", db)
    assert missing.exit_code != 0 and "no stored terrain named 'stepgap'" in missing.output
    flat = run("terrains", "delete", "flat", "--db", db)
    assert flat.exit_code != 0 and "never deleted" in flat.output
    gone = run("terrains", "delete", "s4", "--db", db)
    assert gone.exit_code == 0 and f"terrain {t['id']} s4 deleted" in gone.output, gone.output
    assert run("terrains", "show", t["id"], "--db", db).exit_code != 0
    flat_kind = run("terrains", "add", "--generate", "flat", "--db", db)  # a preset, not a course: nothing stored
    assert flat_kind.exit_code == 2 and "'flat' is a preset, not a kind of course" in flat_kind.output
    assert "--terrain flat" in flat_kind.output
    for options, phrase in [(["length=1e9"], "generate.options.length: must lie in (-2, 1000]"),
                            (["tread=0.1", "length=500"], "would have 4982 segments"),
                            # trial defect (issue 32): a 10 m rise was stored; the ranges are what a 1 m leg meets
                            (["step_height=10"], "generate.options.step_height: must lie in (0, 0.5] (m), got 10 "
                                                 "(a rise over L0/2 is a wall"),
                            (["max_flight=100"], "generate.options.max_flight: must lie in [1, 20] (steps), got 100"),
                            (["bogus=1"], "stairs takes no option 'bogus'; its options: step_height, tread")]:
        flags = [a for o in options for a in ("--option", o)]
        out = run("terrains", "add", "--generate", "stairs", *flags, "--db", db)
        assert out.exit_code == 2 and phrase in out.output and "internal error" not in out.output, out.output


def test_terrains_presets_lists_each_with_its_parameters(run):
    # trial defect: no command listed the presets
    out = run("terrains", "presets")
    assert out.exit_code == 0, out.output
    for name in terrain_courses.PRESETS:
        assert f"│ {name} " in out.output, name
    assert "direction=up" in out.output and "flat ground at height 0" in out.output
    listed = json.loads(run("terrains", "presets", "--json").stdout)
    assert [p["name"] for p in listed] == list(terrain_courses.PRESETS)
    assert listed[1]["parameters"]["direction"] == "up" and listed[1]["kind"] == "stairs"


def test_terrains_list_shows_descriptions_whole(run, tmp_path):
    # trial defect: the listing cut every description at 50 characters
    db = f"sqlite:///{tmp_path / 'h.db'}"
    words = ("two steps up of 0.1 m, then a gap of 0.3 m, then rough ground to the end of the course, for a trial of "
             "the foothold law on mixed ground")
    path = tmp_path / "course.json"
    path.write_text(json.dumps({"segments": [[-2, 1, 0], [1, 2, 0.1], [2, 5, 0.2], [5.3, 12, 0.2]]}))
    assert run("terrains", "add", "--file", path, "--name", "course", "--description", words, "--db", db).exit_code == 0
    out = run("terrains", "list", "--db", db)
    assert out.exit_code == 0, out.output
    rows = [line for line in out.output.splitlines() if line.startswith("│")]
    shown = " ".join(line.rsplit("│", 2)[1].strip() for line in rows[1:])  # its description cells, wrapped
    assert shown == words and max(len(line) for line in out.output.splitlines()) <= 140
    # one row, its other cells each on one line
    assert "│ course │" in rows[1] and all(set(line.rsplit("│", 2)[0]) <= {"│", " "} for line in rows[2:])


def test_plot_draws_a_terrain_plan_over_its_ground(db, run, tmp_path):
    # trial defect 3: --plot refused a plan on a terrain
    png = tmp_path / "plan.png"
    res = run("plan", "--terrain", "stairs", "--from", "0,3,1.3", "--to", "3,1.3", "--goal-x", "10", "--plot", png,
              "--db", db)
    assert res.exit_code == 0, res.output
    with Image.open(png) as im:  # the stairs' ground colour (alpha 0.85 over white), drawn under the plan
        pixels = np.array(im.convert("RGB")).astype(float)
    ground = 0.85 * np.array([int(GROUND[i:i + 2], 16) for i in (1, 3, 5)]) + 0.15 * 255
    assert (np.abs(pixels - ground) < 3).all(axis=2).sum() > 10000


def test_execute_a_terrain_plan_prints_its_failures_by_reason(db, run, tmp_path):
    res = run("plan", "--terrain", "stairs", "--from", "0,2,1.3", "--to", "3,1.3", "--goal-x", "5", "--seed", "1",
              "--db", db, "--json")
    assert res.exit_code == 0, res.output
    plan_id = json.loads(res.stdout)["id"]
    blind = run("execute", "--plan", plan_id, "--plant", "fast", "--trials", 3, "--push-sigma", 0.3, "--controller",
                "policy-blind", "--db", db)
    assert blind.exit_code == 0, blind.output
    # the terrain-blind policy trips on a riser: said as people read it (the JSON keeps the key "tripped")
    assert "tripped on a riser: 3" in blind.output and "0.0 %" in blind.output
    gif = tmp_path / "walk.gif"
    aware = run("execute", "--plan", plan_id, "--plant", "fast", "--trials", 2, "--controller", "online-foothold",
                "--animate", gif, "--trial", 1, "--db", db, "--json")
    assert aware.exit_code == 0, aware.output
    ex = json.loads(aware.stdout)
    assert ex["summary"]["success_rate"] == 1.0 and ex["trials"][0]["records"][0]["foothold"] is not None
    with Image.open(gif) as im:  # the hopper over the stairs: their ground's colour in its frames, which move
        frames = [np.array(f.convert("RGB")) for f in ImageSequence.Iterator(im)]
    assert len(frames) > 20 and not np.array_equal(frames[0], frames[-1])
    assert (frames[0] == [int(GROUND[i:i + 2], 16) for i in (1, 3, 5)]).all(axis=2).any()


def test_a_start_no_step_can_leave_gets_its_reason_and_a_short_answer(db, run, tmp_path):
    # a 0.35 m step 0.3 m ahead of an apex 1.3 m high: every foothold leaves the stance below the leg
    f = tmp_path / "riser.json"
    f.write_text(json.dumps({"segments": [[-2, 0.3, 0], [0.3, 12, 0.35]]}))
    res = run("plan", "--terrain", f, "--from", "0,3,1.3", "--to", "3,1.3", "--goal-x", "8", "--db", db, "--json")
    plan = json.loads(res.stdout)
    assert plan["status"] == "no_path" and plan["iterations"] == 0  # answered before any iteration ran
    assert "h = 0.35 m" in plan["advice"] and "no step can leave the start" in plan["message"]
    shown = run("plan", "--terrain", f, "--from", "0,3,1.3", "--to", "3,1.3", "--goal-x", "8", "--db", db)
    assert "advice: every foothold the start can reach" in shown.output


def test_the_cli_budget_counts_from_when_planning_begins(db, run):
    # sst runs its whole budget; planning had 90 % of it (the rest kept for answering), loading not counted
    res = run("plan", "--terrain", "rough", "--from", "0,2,1.3", "--to", "6.5,1.9", "--goal-x", "15", "--planner",
              "sst", "--max-nodes", "10000", "--time-budget-ms", "400", "--db", db, "--json")
    plan = json.loads(res.stdout)
    assert plan["status"] == "time_budget_exceeded" and 340 <= plan["planning_budget_ms"] <= 360
    assert plan["elapsed_ms"] >= 355  # it planned for that long


def test_a_terrain_file_with_keys_it_does_not_take_is_refused(run, tmp_path):
    # trial defect (issue 32): a file's other keys were dropped silently, the terrain stored or planned on without them
    db = f"sqlite:///{tmp_path / 'h.db'}"
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"segments": [[-2, 9, 0]], "nmae": "mine", "gap": 0.3}))
    out = run("terrains", "add", "--file", path, "--db", db)
    assert out.exit_code == 2 and "holds keys 'nmae', 'gap' it does not take; the keys: \"segments\", \"name\", " \
        "\"description\" (or a bare list of segments)" in out.output, out.output
    assert json.loads(run("terrains", "list", "--db", db, "--json").stdout)["total"] == 1  # flat alone: none stored
    path.write_text(json.dumps({"segments": [[-2, 9, 0]], "name": "nine"}))  # a name: no inline terrain has one
    plan = run("plan", "--terrain", path, "--from", "0,2,1.3", "--to", "3,1.3", "--db", db)
    assert plan.exit_code == 2 and "--terrain: " in plan.output and "holds a key 'name' it does not take; the keys: " \
        "\"segments\", \"description\"" in plan.output, plan.output
    path.write_text(json.dumps({"description": "no ground"}))
    assert "holds no \"segments\"" in run("terrains", "add", "--file", path, "--db", db).output
    # what a file may hold: the name and description (POST /terrains's body), or the bare list of segments
    path.write_text(json.dumps({"segments": [[-2, 9, 0]], "name": "nine", "description": "nine metres"}))
    added = json.loads(run("terrains", "add", "--file", path, "--db", db, "--json").stdout)
    assert (added["name"], added["description"]) == ("nine", "nine metres")
    ten = json.loads(run("terrains", "add", "--file", path, "--name", "ten", "--db", db, "--json").stdout)
    assert (ten["name"], ten["description"]) == ("ten", "nine metres")  # a flag over the file's, as robots add
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps([[-2, 5, 0]]))
    assert run("terrains", "add", "--file", bare, "--db", db).exit_code == 0
    for command in (("terrains", "add"), ("plan",)):
        assert "bare list of segments" in " ".join(run(*command, "--help").output.split()), command


def test_a_presets_name_is_bad_input_and_a_taken_name_a_conflict(run, tmp_path):
    # trial defect (issue 32): `terrains add --name flat` exited 1, as a failure; every other bad input exits 2
    db = f"sqlite:///{tmp_path / 'h.db'}"
    path = tmp_path / "t.json"
    path.write_text(json.dumps([[-2, 9, 0]]))
    for name, phrase in [("flat", "--name: 'flat' is a preset's name"), ("stairs-up", "'stairs-up' is a preset's"),
                         ("presets", "--name: 'presets' names the list of presets")]:
        out = run("terrains", "add", "--file", path, "--name", name, "--db", db)
        assert out.exit_code == 2 and phrase in out.output, out.output
    assert run("terrains", "add", "--file", path, "--name", "mine", "--db", db).exit_code == 0
    taken = run("terrains", "add", "--file", path, "--name", "mine", "--db", db)  # what is stored decides: a conflict
    assert taken.exit_code == 1 and "exists already (hopper terrains list)" in taken.output, taken.output


def test_terrains_add_names_its_flags_when_given_both_or_neither(run, tmp_path):
    # trial defect (issue 32): both --file and --generate said "give the segments or generate", the REST fields
    db = f"sqlite:///{tmp_path / 'h.db'}"
    path = tmp_path / "t.json"
    path.write_text(json.dumps([[-2, 9, 0]]))
    for args, phrase in [(("--file", path, "--generate", "stairs"), "error: give --file or --generate, not both"),
                         ((), "error: give --file FILE.json or --generate KIND")]:
        out = run("terrains", "add", *args, "--db", db)
        assert out.exit_code == 2 and phrase in out.output and "segments" not in out.output, out.output
    assert json.loads(run("terrains", "list", "--db", db, "--json").stdout)["total"] == 1  # flat alone: none stored
