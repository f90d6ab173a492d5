"""memory_node: the thesis's short- and long-term memory as ROS services.

Services (relative to the node's namespace):
  ``memory/lookup_material``   (dexgrip_interfaces/srv/LookupMaterial)
  ``memory/update_material``   (dexgrip_interfaces/srv/UpdateMaterial)
  ``memory/get_last_object``   (dexgrip_interfaces/srv/GetLastObject)
  ``memory/set_last_object``   (dexgrip_interfaces/srv/SetLastObject)

Parameters
----------
  ``database`` (string, read-only): SQLite file; default under the user's data
  directory (``$XDG_DATA_HOME/dexgrip/memory.sqlite3``).
  ``memory_weight`` (double): k of ``new = k*old + (1-k)*last``, 0.9 < k < 1.

The node refuses to start on a database it must not touch (corrupt, foreign,
newer schema) rather than overwrite it. Invalid records are rejected in the
service response; the node keeps running.

"""

from __future__ import annotations

from dexgrip_interfaces.srv import GetLastObject, LookupMaterial, SetLastObject, UpdateMaterial
from rclpy.node import Node

from dexgrip_ros.errors import UserError
from dexgrip_ros.memory import (
    DEFAULT_MEMORY_WEIGHT,
    MemoryStore,
    RecordError,
    validate_memory_weight,
)
from dexgrip_ros.msgconv import (
    last_object_from_msg,
    last_object_to_msg,
    record_from_msg,
    record_to_msg,
)
from dexgrip_ros.nodeutil import (
    EndpointReporter,
    ParameterValidator,
    float_param,
    plain_param,
    run_node,
)
from dexgrip_ros.paths import default_memory_database


class MemoryNode(Node):
    """Serves lookups and updates of the memory database."""

    NAME = "memory_node"

    def __init__(self, **kwargs) -> None:
        # kwargs go to rclpy's Node (context, parameter_overrides, namespace, ...).
        super().__init__(self.NAME, **kwargs)
        self.declare_parameter("database", str(default_memory_database()), plain_param(
            "SQLite file of the memory; applies at start only (the file stays open)",
            read_only=True))
        self.declare_parameter("memory_weight", DEFAULT_MEMORY_WEIGHT, float_param(
            "k of friction_new = k*old + (1-k)*last (thesis 4.8), 0.9 < k < 1; applies to "
            "the next update", 0.9, 1.0))
        ParameterValidator(self, {
            "database": lambda v: None if str(v).strip() else "must be a file path",
            "memory_weight": self._check_weight,
        })
        path = self.get_parameter("database").value
        # exclusive: a second memory_node on this file refuses to start, instead of
        # applying every request a second time
        self.store: MemoryStore = MemoryStore(path, self.get_parameter("memory_weight").value,
                                              exclusive=True)
        self.add_post_set_parameters_callback(self._on_params_set)
        self.create_service(LookupMaterial, "memory/lookup_material", self._lookup)
        self.create_service(UpdateMaterial, "memory/update_material", self._update)
        self.create_service(GetLastObject, "memory/get_last_object", self._get_last)
        self.create_service(SetLastObject, "memory/set_last_object", self._set_last)
        EndpointReporter(self)
        self.get_logger().info(
            f"memory at {self.store.path} ({self.store.count()} materials, "
            f"k={self.store.memory_weight})")

    @staticmethod
    def _check_weight(value: object) -> str | None:
        try:
            validate_memory_weight(value)  # type: ignore[arg-type]
        except RecordError as exc:
            return str(exc)
        return None

    def _on_params_set(self, params) -> None:
        for p in params:
            if p.name == "memory_weight":
                self.store.memory_weight = float(p.value)

    def _lookup(self, req: LookupMaterial.Request,
                res: LookupMaterial.Response) -> LookupMaterial.Response:
        try:
            rec = self.store.lookup(req.material)
        except UserError as exc:
            res.found, res.message = False, str(exc)
            return res
        res.found = rec is not None
        if rec is not None:
            res.record = record_to_msg(rec)
        else:
            res.message = f"material '{req.material}' is not in memory"
        return res

    def _update(self, req: UpdateMaterial.Request,
                res: UpdateMaterial.Response) -> UpdateMaterial.Response:
        try:
            rec = self.store.update(record_from_msg(req.observed))
        except UserError as exc:
            self.get_logger().warning(f"update rejected: {exc}")
            res.success, res.message = False, str(exc)
            return res
        res.success, res.record = True, record_to_msg(rec)
        return res

    def _get_last(self, req: GetLastObject.Request,
                  res: GetLastObject.Response) -> GetLastObject.Response:
        try:
            obj = self.store.last_object()
        except UserError as exc:      # the response has no message field: say it in the log
            self.get_logger().warning(f"get_last_object failed: {exc}")
            res.found = False
            return res
        res.found = obj is not None
        if obj is not None:
            res.last_object = last_object_to_msg(obj)
        return res

    def _set_last(self, req: SetLastObject.Request,
                  res: SetLastObject.Response) -> SetLastObject.Response:
        try:
            self.store.set_last_object(last_object_from_msg(req.last_object))
        except UserError as exc:
            self.get_logger().warning(f"last object rejected: {exc}")
            res.success, res.message = False, str(exc)
            return res
        res.success = True
        return res

    def destroy_node(self) -> None:
        """Close the database (checkpointing the WAL) before the node goes."""
        store = getattr(self, "store", None)
        if store is not None:
            store.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dexgrip_ros memory_node``."""
    return run_node(MemoryNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
