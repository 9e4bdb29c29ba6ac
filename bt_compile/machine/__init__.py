"""The general event machine of :mod:`bt_compile.interpreter`, one concern per module: ``state`` (error
codes, node memory, ``TreeState``), ``halt`` (reset / halt, timers), ``decision`` (handler protocol), ``controls``
and ``decorators`` (node handlers), ``events`` (one event)."""
