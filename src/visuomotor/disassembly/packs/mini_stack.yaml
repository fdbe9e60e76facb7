# A one-stack pack of two prismatic modules: the smallest pack description the planner can take apart.
#
# Cut down from generic_prismatic (same module type and stack build): one stack of 2 modules between a fixed end
# frame and a bolted end plate (4 M10 through-bolts), one series bus bar (2 M6 bolts) under a clipped cover, no
# lid, no mounting nuts. Used by the quick planner benchmark and the tests; try the planner on it in a minute:
# `visuomotor disassemble --pack mini_stack --out out/mini`.
name: mini_stack
title: One stack of two prismatic 3s1p NMC modules (a test pack)
description: >-
  Two prismatic NMC modules in one stack with a bolted end plate, one series bus bar under a clipped cover.
frame: origin at the centre of the lower-case floor; x to the front (stack end plates), y to the left, z up
mass_kg: "${pack_mass_kg}"
parameters:
  pack_mass_kg: 40.0             # uncertain (the lower case takes what the listed parts leave)
  module_mass_kg: 6.0            # uncertain ±0.3
  module_resistance_ohm: 0.0024  # DC internal resistance of a new module (3 × 0.8 mΩ cells, uncertain)
  cell_mass_kg: 1.6
  cell_thickness_m: 0.0135
  cell_capacity_ah: 72.0
  upper_case_mass_kg: 6.5        # aluminium sheet lid (uncertain)
  upper_case_sealant_n: 0.0      # gasket adhesion on lifting (0: a clean gasket)
  end_plate_mass_kg: 1.4
  end_plate_bolt_engaged_m: 0.018
  bus_bar_bolt_torque_nm: 6.0
  bus_bar_cover_adhesion_n: 0.0
cell_types:
  nmc_72ah_prismatic:
    size_m: [0.300, 0.187, "${cell_thickness_m}"]
    mass_kg: "${cell_mass_kg}"
    capacity_ah: "${cell_capacity_ah}"
    nominal_voltage_v: 3.65
    chemistry: NMC622 / graphite (aluminium-can prismatic)
module_types:
  prismatic_3s1p:
    size_m: [0.310, 0.195, 0.046]   # length (along y), width (vertical), thickness (along the stack)
    mass_kg: "${module_mass_kg}"
    cell_type: nmc_72ah_prismatic
    series: 3
    parallel: 1
    nominal_voltage_v: 10.95
    internal_resistance_ohm: "${module_resistance_ohm}"
    terminal_face: "+width"
    terminal_spacing_m: 0.21
    terminal_height_m: 0.008
    terminal_size_m: 0.014
    cover_mass_kg: 0.35
    cover_thickness_m: 0.0015
electrical:
  soc_min: 0.2
  soc_max: 0.7
  soh_mean: 0.84
  soh_std: 0.06
  soh_min: 0.5
  resistance_aging: 2.0
  resistance_spread: 0.06
  defect_rate: 0.03
stacks:
  - id: stack_lh
    module_type: prismatic_3s1p
    count: 2
    center_m: [0.27, 0.245, 0.1125]      # end frame and plate stand on the 5 mm floor; modules 10 mm above it
    stacking_axis: "+x"
    module_axes: {length: "+y", width: "+z", thickness: "+x"}   # on edge, terminals up
    gap_m: 0.002
    end_plate:
      thickness_m: 0.015
      margin_m: 0.01
      mass_kg: "${end_plate_mass_kg}"
      bolts: {thread: M10, engaged_length_m: "${end_plate_bolt_engaged_m}"}
      bolt_inset_m: 0.03
    mounting: null
    bus_bars:
      size_m: [0.07, 0.025, 0.003]
      bolts: {thread: M6, engaged_length_m: 0.009, tightening_torque_nm: "${bus_bar_bolt_torque_nm}"}
    bus_bar_cover: {thickness_m: 0.004, material: plastic, fastener: clip, adhesion_n: "${bus_bar_cover_adhesion_n}"}
    terminal_covers: false
components:
  - id: lower_case
    type: lower_case
    name: lower case (tray)
    material: steel
    boxes:
      - {size_m: [1.30, 1.00, 0.005], pos_m: [0, 0, 0.0025]}     # floor
      - {size_m: [0.004, 1.00, 0.045], pos_m: [0.648, 0, 0.0275]}  # walls
      - {size_m: [0.004, 1.00, 0.045], pos_m: [-0.648, 0, 0.0275]}
      - {size_m: [1.30, 0.004, 0.045], pos_m: [0, 0.498, 0.0275]}
      - {size_m: [1.30, 0.004, 0.045], pos_m: [0, -0.498, 0.0275]}
      - {size_m: [0.006, 0.94, 0.03], pos_m: [-0.10, 0, 0.02]}     # cross rib between the stacks and the rear bay
benchmark_targets:
  unbolt: [stack_lh.end_plate.b01]
  remove_part: [stack_lh.bb01]
  sort: [stack_lh.m01, stack_lh.m02]
