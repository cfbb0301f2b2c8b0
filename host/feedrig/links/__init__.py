"""Transports between the host and a rig: the links, below the rig and above feedrig.errors.

- :mod:`feedrig.links.base`: the :class:`~feedrig.links.base.Link` protocol every link
  implements, and its typed results (``Refusal``, ``TraceChunk``, ``RunResult``);
- :mod:`feedrig.links.linked`: the in-process link (firmware core and plant in this process);
- :mod:`feedrig.links.can_link` (with ``can_protocol``, ``can_pair``): the CAN link;
- :mod:`feedrig.links.lcm_link`: firmware (``feedrig-fw``) and plant
  (``feedrig-plant``) as two processes talking LCM (UDP multicast);
  :class:`~feedrig.links.lcm_link.LcmLink` implements the :class:`feedrig.links.base.Link`
  protocol and either spawns its own pair or attaches to a running one.
- :mod:`feedrig.links.procs`: starting, supervising and stopping such a pair,
  and the state file ``feedrig rig up|down|status`` keeps.
"""
