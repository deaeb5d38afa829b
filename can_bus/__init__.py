"""CAN bus of the COCrIP drives: CANopen/CiA 402 protocol foundations.

- `can_bus.dbc`: the frame layout (PDOs, SYNC, NMT, heartbeat, EMCY, SDO) as data and the
  generated `cocrip.dbc`;
- `can_bus.cia402`: emulated CiA 402 drive nodes (state machine, object dictionary, PDOs);
- `can_bus.busload`: bus load per bus and control rate (`python -m can_bus load`);
- `can_bus.drives`: drive names, kinds and node IDs;
- `can_bus.network`: the network as one co-simulation component (`CanNetwork`, `CanConfig`),
  built from `can_bus.wire` (arbitration and time on the wire), `can_bus.host_node` (the
  host controller as a bus node), `can_bus.layout` (PDO signals <-> FMU ports) and
  `can_bus.sdo` (expedited SDO). Not imported here: it needs cosim.master, the component
  protocol (can_bus imports nothing else of cosim but its did-you-mean and command-line
  shell; tests/test_dependencies.py keeps it so).
- `can_bus.replay`: a recorded log's host frames replayed against a scenario, the drives'
  feedback compared (`python -m cosim replay`; .log, .asc or .blf, time origin from the
  log itself unless --offset is given). Not imported here either.
- `can_bus.socketcan`: whether a Linux vcan interface can be used (created where permitted),
  to run drives on the kernel's CAN stack.
"""
from can_bus.busload import BusConfig, BusLoad, BusOverload, ConfigError, bus_loads, check
from can_bus.cia402 import DriveCommand, DriveNode, Mode, Rx, State, StateMachine, drive_nodes
from can_bus.dbc import DBC_PATH, build_database, load_database
from can_bus.drives import DEFAULT_NODES, Drive, DriveKind, drives

__all__ = ["BusConfig", "BusLoad", "BusOverload", "ConfigError", "bus_loads", "check", "DriveCommand",
           "DriveNode", "Mode", "Rx", "State", "StateMachine", "drive_nodes", "DBC_PATH", "build_database",
           "load_database", "DEFAULT_NODES", "Drive", "DriveKind", "drives"]
