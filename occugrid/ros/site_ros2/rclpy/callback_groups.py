"""rclpy.callback_groups: the groups exist; the replay runs every callback one at a time, as the
single-threaded executor does whatever the group."""

from __future__ import annotations


class CallbackGroup:
    def can_execute(self, entity: object) -> bool:
        return True


class MutuallyExclusiveCallbackGroup(CallbackGroup):
    pass


class ReentrantCallbackGroup(CallbackGroup):
    pass
