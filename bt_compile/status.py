"""BehaviorTree.CPP node statuses as small integers (same order as BT.CPP's ``NodeStatus``)."""

IDLE = 0
RUNNING = 1
SUCCESS = 2
FAILURE = 3
SKIPPED = 4
#: Not a BT.CPP status: the interpreter's marker for "a leaf broke a contract" (e.g. a sync action
#: returned RUNNING, which BT.CPP turns into a LogicError). An episode that sees it ends.
ERROR = 5

NAMES = ("IDLE", "RUNNING", "SUCCESS", "FAILURE", "SKIPPED", "ERROR")
BY_NAME = {n: i for i, n in enumerate(NAMES)}


def name(status: int) -> str:
    """The BT.CPP name of an integer status."""
    return NAMES[int(status)]
