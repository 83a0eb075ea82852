"""The grasp mission: state machine (:mod:`.machine`), config (:mod:`.config`), the one
setpoint guard (:mod:`.guard`), point-to-point moves (:mod:`.moves`), grasp geometry
(:mod:`.geometry`), the planner seam (:mod:`.planning`) and the flight-log front
(:mod:`.recorder`). It talks only to :mod:`fly.interfaces`."""
