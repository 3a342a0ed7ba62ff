"""Ctrl-C during a call that drops it (numba's compile callbacks) still stops training."""

from __future__ import annotations

import ctypes
import os
import signal
import sys

import pytest

import learners
from tlkit.interrupts import deferred_interrupt


def _ctrl_c_in_a_ctypes_callback() -> None:
    """SIGINT delivered inside a ctypes callback, as llvmlite's are while numba compiles: ctypes drops the error."""
    ctypes.CFUNCTYPE(None)(lambda: os.kill(os.getpid(), signal.SIGINT))()


def test_a_ctrl_c_inside_a_ctypes_callback_is_dropped_without_the_guard(monkeypatch):
    dropped = []
    monkeypatch.setattr(sys, "unraisablehook", lambda unraisable: dropped.append(unraisable.exc_type))
    _ctrl_c_in_a_ctypes_callback()  # returns: the interrupt is gone (this is what the guard is for)
    assert dropped == [KeyboardInterrupt]


def test_the_guard_raises_it_when_the_block_ends():
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupt():
            _ctrl_c_in_a_ctypes_callback()
            reached = True
    assert reached
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_worker_that_ignores_sigint_keeps_ignoring_it():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with deferred_interrupt():
            os.kill(os.getpid(), signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


def test_ctrl_c_while_the_kernel_compiles_stops_training_after_the_chunk(monkeypatch):
    learner = learners.SemiDecentralizedQ(learners.GridGame(learners.load_scenario("paper")))
    kernel = type(learner)._kernel
    learner.train([0, 1], episodes=1)  # compiled here: the chunk below ends well within the interrupt's grace

    def compiling(*args):
        _ctrl_c_in_a_ctypes_callback()
        return kernel(*args)

    monkeypatch.setattr(type(learner), "_kernel", staticmethod(compiling))
    result = learner.train([0, 1], episodes=500, interruptible=True)
    assert result.interrupted and result.episodes == 1  # the first chunk is one episode, kept whole
