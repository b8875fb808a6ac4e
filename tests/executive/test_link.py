"""The link's one place of sending: a request is sent when new, again on one period, a turn only
while the rover has not taken it, STOP when nothing is asked; a non-finite parameter never goes out."""

from __future__ import annotations

import math

import pytest

from aroa_bt.drivers.rover import Command, Pose
from aroa_bt.drivers.link import CommandRequest, RoverLink
from aroa_bt.testing import ManualClock, MockRover


def make():
    clock = ManualClock()
    rover = MockRover(clock)
    return clock, rover, RoverLink(rover, clock, resend_period=0.5)


def test_a_non_finite_parameter_never_reaches_the_rover():
    clock, rover, link = make()
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="non-finite"):
            link.send(Command.TURN_RIGHT, bad)
        with pytest.raises(ValueError, match="non-finite"):
            link.flush(CommandRequest(Command.TURN_LEFT, bad))
    assert rover.sent == [] and link.sent.command is None


def test_new_requests_go_at_once_the_same_again_each_period():
    clock, rover, link = make()
    link.flush(CommandRequest(Command.FORWARD, 0.1))
    assert rover.commands == [Command.FORWARD]
    for _ in range(14):  # 0.47 s: nothing new
        clock.advance(1 / 30)
        link.flush(CommandRequest(Command.FORWARD, 0.1))
    assert rover.commands == [Command.FORWARD]
    clock.advance(0.04)
    link.flush(CommandRequest(Command.FORWARD, 0.1))
    assert rover.commands == [Command.FORWARD] * 2
    link.flush(CommandRequest(Command.FORWARD, 0.15))  # another speed is another command
    assert rover.last == (Command.FORWARD, 0.15)


def test_no_request_is_stop_at_once():
    clock, rover, link = make()
    link.flush(CommandRequest(Command.FORWARD, 0.1))
    clock.advance(1 / 30)
    link.flush(None)
    assert rover.last == (Command.STOP, 0.0)


def test_a_turn_is_resent_only_while_not_taken():
    clock, rover, link = make()
    link.flush(CommandRequest(Command.TURN_RIGHT, 30.0))
    clock.advance(0.6)
    rover.report(take_commands=False)  # lost on the way
    link.flush(CommandRequest(Command.TURN_RIGHT, 30.0))
    assert rover.commands == [Command.TURN_RIGHT] * 2
    rover.report()  # taken (turning, then done)
    rover.report(Pose(0.0, 0.0, 30.0), Command.STOP)
    clock.advance(0.6)
    link.flush(CommandRequest(Command.TURN_RIGHT, 30.0))
    assert rover.commands == [Command.TURN_RIGHT] * 2  # taken again, it would turn again


def test_a_turn_goes_to_the_rover_in_its_odometrys_frame():
    """The localisation's heading correction (mission less odometry) is taken off a new turn's
    target; a resend repeats what the rover was sent though the correction has moved since."""
    clock, rover, link = make()
    link.flush(CommandRequest(Command.TURN_RIGHT, 30.0), heading_correction=2.5)
    assert rover.last == (Command.TURN_RIGHT, 27.5)
    assert link.sent.parameter == 30.0 and link.sent.rover_parameter == 27.5
    clock.advance(0.6)
    rover.report(take_commands=False)
    link.flush(CommandRequest(Command.TURN_RIGHT, 30.0), heading_correction=3.0)
    assert rover.last == (Command.TURN_RIGHT, 27.5)
    link.flush(CommandRequest(Command.TURN_LEFT, -179.0), heading_correction=3.0)
    assert rover.last == (Command.TURN_LEFT, 178.0)  # wrapped
    link.flush(CommandRequest(Command.FORWARD, 0.1), heading_correction=3.0)
    assert rover.last == (Command.FORWARD, 0.1)  # a speed is no heading
