"""Figures read at a glance: one colour per motor type, learned solid, classical dashed, optimal dotted."""
from mmtorchrl.eval.figures import MOTOR_COLOURS, line_style, line_styles


def test_colour_follows_the_motor_and_the_line_the_kind_of_controller():
    assert line_style("full-control (free_full_control)") == {"color": MOTOR_COLOURS["full-control"], "linestyle": "-"}
    assert line_style("full-control (baseline)") == {"color": MOTOR_COLOURS["full-control"], "linestyle": "--"}
    assert line_style("full-control (DP)") == {"color": MOTOR_COLOURS["full-control"], "linestyle": ":"}
    assert line_style("rotor R=5 (baseline)")["color"] == MOTOR_COLOURS["rotor R=5"]
    assert len(set(MOTOR_COLOURS.values())) == len(MOTOR_COLOURS)  # no two motor types share a colour


def test_two_controllers_of_one_motor_and_kind_never_look_alike():
    labels = ["rotor R=1 (free_rotor_R1)", "rotor R=1 (my_run/best)", "rotor R=1 (baseline)", "rotor R=1 (DP)"]
    styles = [(s["color"], s["linestyle"]) for s in line_styles(labels)]
    assert len(set(styles)) == 4
    assert styles[0] == (MOTOR_COLOURS["rotor R=1"], "-") and styles[2] == (MOTOR_COLOURS["rotor R=1"], "--")
    assert styles[1][1] == "-" and styles[1][0] != MOTOR_COLOURS["rotor R=1"]


def test_many_controllers_of_one_kind_still_get_a_style_each():
    labels = [f"full-control (run{k})" for k in range(30)]
    styles = line_styles(labels)
    assert len(styles) == 30 and len({s["color"] for s in styles[:16]}) == 16
