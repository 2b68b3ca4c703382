# JSON-schema fragment (draft 2020-12) of the `mdp` block of a SysAdmin ring (rdabs.domains.sysadmin).
# The number of machines N is not part of the block: it comes from the sweep key (sysadmin_n).
$schema: https://json-schema.org/draft/2020-12/schema
description: 'SysAdmin: the ring of N machines, one block for every N of sysadmin_n (paper App. G, "SysAdmin").'
type: object
additionalProperties: false
required:
- p_base
- rho
- p_recover
- p_reboot
- c_reboot
properties:
  p_base:
    type: number
    minimum: 0
    maximum: 1
    description: 'SysAdmin base survival probability. An up machine that is not rebooted stays up with
      probability clip(p_base - rho k, 0, 1), k its number of down ring neighbours (paper App. G, "SysAdmin").
      Published: 0.95.'
  rho:
    type: number
    minimum: 0
    description: 'SysAdmin neighbour penalty. The drop of the survival probability per down ring neighbour
      (raw count, not degree-normalised). Published: 0.15.'
  p_recover:
    type: number
    minimum: 0
    maximum: 1
    description: 'SysAdmin recovery probability. A down machine that is not rebooted comes up with this
      probability. Published: 0.05.'
  p_reboot:
    type: number
    minimum: 0
    maximum: 1
    description: 'SysAdmin reboot success probability. The rebooted machine is up next step with this
      probability, whatever its state. Published: 0.95.'
  c_reboot:
    type: number
    description: 'SysAdmin reboot cost. Subtracted from the reward (1/N) sum_i x_i whenever the action
      is a reboot. Published: 0.2.'
