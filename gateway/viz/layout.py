"""The Foxglove layout shipped as ``docs/foxglove-layout.json``, built from the SDK's types.

The 3-D scene (rocks, the rover estimated and true, both paths, the elevation grid and
its 3×3 cells, following the rover), the left camera, the event log, and plots of the
wheel speeds (measured and commanded), the steering, the gyro and tilt, and the FSM
state over time. ``python -m gateway.viz.layout > docs/foxglove-layout.json`` rewrites
the file (a test checks that it is current).
"""

from __future__ import annotations

import json

import foxglove.layouts as fl

from gateway.viz.frames import BASE_LINK, WORLD

WHEEL_COLOURS = ("#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948")
WHEEL_NAMES = ("LF", "LM", "LR", "RF", "RM", "RR")


def _scene() -> fl.ThreeDeePanel:
    topics: dict[str, fl.BaseRendererTopicSettings] = {
        "/scene/rocks": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        "/scene/rover": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        "/elevation/occupancy": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        "/elevation/grid": fl.BaseRendererGridTopicSettings(visible=True),
        "/path/estimate": fl.BaseRendererPosesTopicSettings(visible=True),
        "/path/truth": fl.BaseRendererPosesTopicSettings(visible=True),
        "/pose/estimate": fl.BaseRendererPoseTopicSettings(visible=True),
        "/pose/truth": fl.BaseRendererPoseTopicSettings(visible=False),
        "/camera/left/image": fl.BaseRendererCameraTopicSettings(visible=False),
    }
    return fl.ThreeDeePanel(
        title="Scene",
        config=fl.ThreeDeeConfig(
            follow_tf=BASE_LINK,
            fixed_frame=WORLD,
            follow_mode="follow-position",
            topics=topics,
            layers={"grid": fl.BaseRendererGridLayerSettings(visible=True)},
        ),
    )


def _plot(title: str, series: list[tuple[str, str, str]]) -> fl.PlotPanel:
    """A plot of (message path, label, colour) series against time."""
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=path, label=label, color=colour, enabled=True)
                for path, label, colour in series
            ],
            show_legend=True,
            x_axis_val="timestamp",
        ),
    )


def layout() -> fl.Layout:
    """The layout of the module docstring."""
    wheels = [
        (f"/telemetry/wheels.wheels[{i}].velocity_rad_s", name, WHEEL_COLOURS[i])
        for i, name in enumerate(WHEEL_NAMES)
    ]
    commanded = [("/telemetry/wheels.wheels[0].velocity_cmd_rad_s", "LF cmd", "#888888")]
    steering = [
        ("/telemetry/wheels.steering[0].angle_rad", "LF", "#4e79a7"),
        ("/telemetry/wheels.steering[1].angle_rad", "RF", "#e15759"),
        ("/telemetry/wheels.steering[0].angle_cmd_rad", "LF cmd", "#888888"),
    ]
    imu = [
        ("/telemetry/imu.rate_z_rad_s", "gyro z (rad/s)", "#4e79a7"),
        ("/telemetry/imu.roll_rad", "roll (rad)", "#f28e2b"),
        ("/telemetry/imu.pitch_rad", "pitch (rad)", "#59a14f"),
    ]
    state = fl.StateTransitionsPanel(
        title="FSM state",
        config=fl.StateTransitionsConfig(
            paths=[
                fl.StateTransitionsSeries(value="/telemetry/state.fsm_state", label="FSM"),
                fl.StateTransitionsSeries(value="/telemetry/state.mode", label="mode"),
            ]
        ),
    )
    events = fl.LogPanel(title="Events", config=fl.LogConfig(topic_to_render="/events"))
    image = fl.ImagePanel(
        title="Left camera",
        config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(
                image_topic="/camera/left/image", calibration_topic="/camera/left/calibration"
            )
        ),
    )
    plots = fl.SplitContainer(
        direction="row",
        items=[
            fl.SplitItem(proportion=1, content=_plot("Wheel speeds (rad/s)", wheels + commanded)),
            fl.SplitItem(proportion=1, content=_plot("Steering (rad)", steering)),
            fl.SplitItem(proportion=1, content=_plot("Gyro and tilt", imu)),
            fl.SplitItem(proportion=1, content=state),
        ],
    )
    top = fl.SplitContainer(
        direction="row",
        items=[
            fl.SplitItem(proportion=2, content=_scene()),
            fl.SplitItem(
                proportion=1,
                content=fl.SplitContainer(
                    direction="column",
                    items=[
                        fl.SplitItem(proportion=1, content=image),
                        fl.SplitItem(proportion=1, content=events),
                    ],
                ),
            ),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="column",
            items=[
                fl.SplitItem(proportion=3, content=top),
                fl.SplitItem(proportion=2, content=plots),
            ],
        )
    )


def layout_json() -> str:
    """The layout as the file holds it: indented JSON and a final newline."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
