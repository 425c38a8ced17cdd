"""ROS names and the parameter server of the in-process master, as rospy and rosmaster have them."""

from __future__ import annotations

import pytest

from occugrid.ros import node
from occugrid.ros.node import ParamServer, auto_type, canonicalize, namespace_of, resolve


def test_private_name_goes_under_the_node_name() -> None:
    assert resolve("~x/num", "/mapper") == "/mapper/x/num"
    assert resolve("~x/num", "/robot1/mapper") == "/robot1/mapper/x/num"


def test_relative_name_goes_into_the_node_namespace() -> None:
    assert resolve("scan", "/mapper") == "/scan"
    assert resolve("scan", "/robot1/mapper") == "/robot1/scan"
    assert resolve("vis/map", "/robot1/mapper") == "/robot1/vis/map"


def test_global_name_is_kept_and_canonicalized() -> None:
    assert resolve("/scan", "/robot1/mapper") == "/scan"
    assert resolve("//vis//map/", "/mapper") == "/vis/map"


def test_empty_name_is_the_namespace() -> None:
    assert resolve("", "/robot1/mapper") == "/robot1/"
    assert namespace_of("/mapper") == "/"
    assert canonicalize("/") == "/"


def test_remapping_applies_to_the_resolved_name() -> None:
    mappings = {"/scan": "/base_scan"}
    assert resolve("scan", "/mapper", mappings) == "/base_scan"
    assert resolve("/scan", "/mapper", mappings) == "/base_scan"
    assert resolve("~scan", "/mapper", mappings) == "/mapper/scan"


def test_master_resolves_remaps_relative_to_the_node() -> None:
    master = node.reset()
    master.configure_node("mapper", namespace="robot1", remaps={"scan": "front/scan"})
    assert master.init_node("mapping_node", argv=[], anonymous=False) == "/robot1/mapper"
    assert master.namespace == "/robot1/"
    assert master.resolve("scan") == "/robot1/front/scan"
    assert master.resolve("/scan") == "/scan"
    assert master.resolve("~x") == "/robot1/mapper/x"


def test_command_line_mappings_name_the_node_and_set_private_params() -> None:
    master = node.reset()
    argv = ["node.py", "__name:=mapper", "__ns:=/r2", "/scan:=/base_scan", "_rate:=5", "plain"]
    assert master.init_node("mapping_node", argv=argv, anonymous=True) == "/r2/mapper"
    assert master.resolve("/scan") == "/base_scan"
    assert master.params.get("/r2/mapper/rate") == 5
    assert node.strip_mappings(argv) == ["node.py", "plain"]


def test_init_node_rejects_a_namespaced_name() -> None:
    with pytest.raises(ValueError, match="namespaces are not allowed in node names"):
        node.reset().init_node("a/b", argv=[], anonymous=False)


def test_setting_a_nested_name_makes_namespaces_dicts() -> None:
    params = ParamServer()
    params.set("/mapper/x/num", 25)
    params.set("/mapper/x/min", -10.0)
    assert params.get("/mapper/x") == {"num": 25, "min": -10.0}
    assert params.get("/mapper") == {"x": {"num": 25, "min": -10.0}}
    assert params.get("/") == {"mapper": {"x": {"num": 25, "min": -10.0}}}


def test_setting_below_a_leaf_replaces_it_with_a_namespace() -> None:
    params = ParamServer()
    params.set("/a", 1)
    params.set("/a/b", 2)
    assert params.get("/a") == {"b": 2}


def test_setting_a_dict_replaces_the_namespace() -> None:
    params = ParamServer()
    params.set("/a/old", 1)
    params.set("/a", {"new": 2})
    assert params.get("/a") == {"new": 2}
    assert not params.has("/a/old")


def test_get_returns_a_copy() -> None:
    params = ParamServer()
    params.set("/a/list", [1, 2])
    params.get("/a")["list"].append(3)
    assert params.get("/a/list") == [1, 2]


def test_missing_parameter_is_a_key_error() -> None:
    params = ParamServer()
    params.set("/a/b", 1)
    with pytest.raises(KeyError):
        params.get("/a/c")
    with pytest.raises(KeyError):
        params.get("/a/b/c")
    assert not params.has("/a/c")
    assert params.has("/a")


def test_delete_removes_leaves_and_namespaces() -> None:
    params = ParamServer()
    params.update({"/m/x/num": 1, "/m/x/min": 2.0, "/m/y": 3})
    params.delete("/m/x/num")
    assert params.get("/m/x") == {"min": 2.0}
    params.delete("/m/x")
    assert params.names() == ["/m/y"]
    with pytest.raises(KeyError):
        params.delete("/m/x")


def test_search_walks_up_from_the_private_namespace() -> None:
    params = ParamServer()
    params.update({"/robot/mapper/x/num": 1, "/robot/rate": 2, "/global_only": 3})
    assert params.search("/robot/mapper", "x/num") == "/robot/mapper/x/num"
    assert params.search("/robot/mapper", "rate") == "/robot/rate"
    assert params.search("/robot/mapper", "global_only") == "/global_only"
    assert params.search("/robot/mapper", "absent") is None


def test_search_matches_on_the_first_namespace_of_the_key() -> None:
    params = ParamServer()
    params.set("/robot/x/other", 1)
    assert params.search("/robot/mapper", "x/num") == "/robot/x/num"


def test_search_rejects_private_and_global_keys() -> None:
    with pytest.raises(ValueError, match="private keys"):
        ParamServer().search("/m", "~x")
    with pytest.raises(ValueError, match="must not be global"):
        ParamServer().search("/m", "/x")


def test_names_lists_every_leaf() -> None:
    params = ParamServer()
    params.update({"/m/x/num": 1, "/m/y": 2, "/top": "a"})
    assert sorted(params.names()) == ["/m/x/num", "/m/y", "/top"]


def test_auto_typing_is_roslaunchs() -> None:
    assert auto_type("10") == 10
    assert auto_type("-10.0") == -10.0
    assert auto_type("0.1") == 0.1
    assert auto_type("true") is True
    assert auto_type("False") is False
    assert auto_type("1e-3") == "1e-3"  # no '.', not an int: roslaunch keeps the string
    assert auto_type("/scan") == "/scan"
