# JSON-schema fragment (draft 2020-12) of the `mdp` block of a SysAdmin ring (rdabs.domains.sysadmin).
# The number of machines N is not part of the block: it comes from the sweep key (sysadmin_n).
$schema: "https://json-schema.org/draft/2020-12/schema"
description: >-
  SysAdmin ring (paper App. G, Guestrin et al. 2003): N machines on a ring that fail more often
  when their neighbours are down; each step the administrator reboots one machine or none.
type: object
additionalProperties: false
required: [p_base, rho, p_recover, p_reboot, c_reboot]
properties:
  p_base:
    type: number
    minimum: 0
    maximum: 1
    description: >-
      Base up probability. Probability that an up machine with no down neighbour stays up.
      Published: 0.95.
  rho:
    type: number
    minimum: 0
    description: >-
      Neighbour penalty. Subtracted from p_base once per down ring neighbour (the result clipped
      to [0, 1]). Published: 0.15.
  p_recover:
    type: number
    minimum: 0
    maximum: 1
    description: >-
      Recovery probability. Probability that a down machine that is not rebooted comes up.
      Published: 0.05.
  p_reboot:
    type: number
    minimum: 0
    maximum: 1
    description: >-
      Reboot success probability. Probability that the rebooted machine is up next step.
      Published: 0.95.
  c_reboot:
    type: number
    description: >-
      Reboot cost. Subtracted from the reward (the fraction of machines up) whenever a machine is
      rebooted. Published: 0.2.
