"""FMI 2.0 logger callbacks that keep the messages of one instance."""
from __future__ import annotations

from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

FMI2_ERROR = 3   # fmi2Status: OK 0, Warning 1, Discard 2, Error 3, Fatal 4


class FmuLogger:
    """The callbacks handed to fmi2Instantiate; `messages` holds (status, category, text) in call order."""

    def __init__(self) -> None:
        self.messages: list[tuple[int, str, str]] = []

        def log(env, instance_name, status, category, message):
            del env, instance_name
            self.messages.append((int(status), (category or b"").decode(errors="replace"),
                                  (message or b"").decode(errors="replace")))

        self._log = fmi2CallbackLoggerTYPE(log)   # kept alive as long as the instance
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._log
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

    def errors(self) -> list[str]:
        return [text for status, _, text in self.messages if status >= FMI2_ERROR]

    def last_error(self) -> str:
        errors = self.errors()
        return errors[-1] if errors else "the FMU logged no message"

    def clear(self) -> None:
        self.messages.clear()
