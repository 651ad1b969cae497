from __future__ import annotations

import copy

import pytest
import yaml

from findrl.paths import CONF_DIR
from findrl.task import (
    EldAction,
    HelAction,
    LocationKind,
    TaskConfigError,
    load_task,
    task_from_dict,
)


def _raw(name: str = "find_study") -> dict:
    return yaml.safe_load((CONF_DIR / "task" / f"{name}.yaml").read_text())


def test_find_study_is_the_papers_room(study_task):
    assert study_task.location_names == ("drawer", "shelf", "cabinet")
    assert {o.description for o in study_task.objects} == {
        "red cup",
        "green cup",
        "yellow cup",
        "red ball",
        "green ball",
        "yellow ball",
        "white ball",
    }
    assert study_task.eld_knows_location_prob == 0.0
    assert study_task.location("drawer").kind is LocationKind.drawer
    assert "cupboard" in study_task.location("cabinet").synonyms
    assert "mug" in study_task.object_kind("cup").synonyms


def test_inventories_follow_the_published_indices(study_task):
    assert [a.index for a in study_task.hel_actions] == [int(a) for a in HelAction]
    assert [a.index for a in study_task.eld_actions] == [int(a) for a in EldAction]
    # DA indices of the authors' table: 1 instruct, 2 acknowledge, 4 check, 6/7 reply yes/no
    assert [
        study_task.da_index(d) for d in ("instruct", "acknowledge", "check", "reply_y", "reply_n")
    ] == [1, 2, 4, 6, 7]
    assert len(study_task.dialogue_acts) == 14


def test_preconditions_are_the_papers_three(study_task):
    req = {a.name: a.requires for a in study_task.hel_actions if a.requires}
    assert req == {"verify_ot": ("ot",), "verify_l": ("l",), "verify_o": ("ot", "l")}


def test_second_task_is_config_only(kitchen_task, study_task):
    assert len(kitchen_task.locations) > len(study_task.locations)
    assert len(kitchen_task.objects) > len(study_task.objects)
    assert kitchen_task.eld_knows_location_prob > 0.5
    assert kitchen_task.hel_action_names == study_task.hel_action_names


@pytest.mark.parametrize(
    ("mutate", "field", "value"),
    [
        (lambda r: r["hel_actions"][1].update(das=["shout"]), "hel_actions[1].das[0]", "shout"),
        (lambda r: r["locations"].append(dict(r["locations"][0])), "locations[3].name", "drawer"),
        (lambda r: r.update(locations=[]), "locations", []),
        (lambda r: r["objects"][0].update(colour="purple"), "objects[0].colour", "purple"),
        (lambda r: r["objects"][0].update(kind="spoon"), "objects[0].kind", "spoon"),
        (lambda r: r["hel_actions"][0].update(name="dance"), "hel_actions[0].name", "dance"),
        (lambda r: r["locations"][0].update(kind="spaceship"), "locations[0].kind", "spaceship"),
        (lambda r: r["hel_actions"][3].update(requires=["o"]), "hel_actions[3].requires[0]", "o"),
        (lambda r: r.update(eld={"knows_location_prob": 1.5}), "eld.knows_location_prob", 1.5),
        (lambda r: r.update(colour=["red"]), "colour", ["red"]),
        (lambda r: r["dialogue_acts"].reverse(), "dialogue_acts[0]", "align"),
        # a word that names two locations, or a location and a kind
        (
            lambda r: r["locations"][1]["synonyms"].append("cupboard"),
            "locations[2].synonyms[0]",
            "cupboard",
        ),
        (
            lambda r: r["object_kinds"][1]["synonyms"].append("Shelf"),
            "object_kinds[1].synonyms[2]",
            "Shelf",
        ),
        (
            lambda r: r["objects"].append({"kind": "cup", "colour": "red", "name": "red_cup_2"}),
            "objects[7]",
            "red cup",
        ),
    ],
)
def test_invalid_task_names_field_and_value(mutate, field, value):
    raw = copy.deepcopy(_raw())
    mutate(raw)
    with pytest.raises(TaskConfigError) as e:
        task_from_dict(raw, source="t.yaml")
    assert e.value.field == field
    assert e.value.value == value
    assert "t.yaml" in str(e.value) and field in str(e.value)


def test_missing_required_action_is_rejected():
    raw = _raw()
    raw["hel_actions"] = [a for a in raw["hel_actions"] if a["name"] != "verify_o"]
    with pytest.raises(TaskConfigError, match="verify_o"):
        task_from_dict(raw)


def test_unknown_task_name_lists_known_ones():
    with pytest.raises(FileNotFoundError, match="find_study"):
        load_task("no_such_task")


def test_task_loads_from_a_yaml_path(tmp_path):
    raw = _raw()
    raw["name"] = "copy"
    p = tmp_path / "copy.yaml"
    p.write_text(yaml.safe_dump(raw))
    assert load_task(p).name == "copy"
    p.write_text("name: [unclosed")
    with pytest.raises(TaskConfigError, match="YAML"):
        load_task(p)


def test_lookup_of_unknown_name_lists_allowed(study_task):
    with pytest.raises(KeyError, match="allowed: drawer, shelf, cabinet"):
        study_task.location("attic")
