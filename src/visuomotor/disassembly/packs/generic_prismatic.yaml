# A generic pack of prismatic modules — a second, deliberately non-Leaf pack description for visuomotor.
#
# Not a particular vehicle: a compact (PHEV / light-EV class) pack of 16 large prismatic NMC modules, 3 cells each
# (3s1p), in two stacks of 8 standing on edge side by side (terminals up), each stack clamped between a fixed end
# frame and a removable end plate (4 M10 through-bolts), held down by one M8 nut at each end. Each stack carries 7
# series bus bars bolted onto the terminal posts (M6) under a clipped bus-bar cover; the two stacks are linked by
# an HV bus bar with M8 nuts behind their fixed ends. The battery management system (BMS) board and the junction
# box sit in the rear bay; an aluminium lid (upper case) is bolted on the lower-case rim and around the service
# disconnect.
#
# Frame: origin at the centre of the lower-case floor, x to the front (the stacks' end plates face +x), y to the
# left, z up (metres). The stacks sit in the front half of the pack so that, with the pack at a set-up's pack_pose,
# they occupy the same part of the cell as the Leaf's front stacks (where set-up 1's arms work). Sized for the
# cell as well as for a car: a bus-bar cover (0.38 × 0.28 m) fits set-up 1's 0.45 m cover bin; a module's
# 0.31 × 0.195 m face fits its 0.35 m bins, its staging fixture and the suction camera's view at the sorting
# stand-off; the stack nuts sit 60 mm clear of the end plates, so the wrench's wrist clears a plate while the socket
# is on a nut.
# Not a published pack: every value is modelled. Values marked "uncertain" are parameters: override them with
# `--param NAME=VALUE` (CLI) or `load_pack("generic_prismatic", {"parameters.NAME": VALUE})`.
name: generic_prismatic
title: Generic prismatic-module pack, 16 × 3s1p NMC modules, 12.6 kWh
description: >-
  16 prismatic NMC modules (3 cells of 72 Ah in series, 10.95 V, 6.0 kg) in two stacks of 8 standing on edge,
  bolted end plates, M6 series bus bars under clipped covers, an inter-stack HV link, a BMS board and a junction
  box in the rear bay, an aluminium lid bolted on the rim.
frame: origin at the centre of the lower-case floor; x to the front (stack end plates), y to the left, z up
mass_kg: "${pack_mass_kg}"
published_envelope_m: [1.30, 1.00, 0.24]
parameters:
  pack_mass_kg: 140.0            # uncertain (the lower case takes what the listed parts leave)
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
    count: 8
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
    mounting: {kind: nut, thread: M8, engaged_length_m: 0.012, count: 2, bracket_m: 0.075}  # a nut at each end
    bus_bars:
      size_m: [0.07, 0.025, 0.003]
      bolts: {thread: M6, engaged_length_m: 0.009, tightening_torque_nm: "${bus_bar_bolt_torque_nm}"}
    bus_bar_cover: {thickness_m: 0.004, material: plastic, fastener: clip, adhesion_n: "${bus_bar_cover_adhesion_n}"}
    frame_blocked_by: [stack_link_bus_bar]
  - id: stack_rh
    module_type: prismatic_3s1p
    count: 8
    center_m: [0.27, -0.245, 0.1125]
    stacking_axis: "+x"
    module_axes: {length: "+y", width: "+z", thickness: "+x"}
    gap_m: 0.002
    end_plate:
      thickness_m: 0.015
      margin_m: 0.01
      mass_kg: "${end_plate_mass_kg}"
      bolts: {thread: M10, engaged_length_m: "${end_plate_bolt_engaged_m}"}
      bolt_inset_m: 0.03
    mounting: {kind: nut, thread: M8, engaged_length_m: 0.012, count: 2, bracket_m: 0.075}  # a nut at each end
    bus_bars:
      size_m: [0.07, 0.025, 0.003]
      bolts: {thread: M6, engaged_length_m: 0.009, tightening_torque_nm: "${bus_bar_bolt_torque_nm}"}
    bus_bar_cover: {thickness_m: 0.004, material: plastic, fastener: clip, adhesion_n: "${bus_bar_cover_adhesion_n}"}
    frame_blocked_by: [stack_link_bus_bar]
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
      # rim flange the lid is bolted down on, 75 mm wide outside the walls (socket and wrist clear the lid's skirt)
      - {size_m: [0.075, 1.15, 0.005], pos_m: [0.6877, 0, 0.0475]}
      - {size_m: [0.075, 1.15, 0.005], pos_m: [-0.6877, 0, 0.0475]}
      - {size_m: [1.30, 0.075, 0.005], pos_m: [0, 0.5377, 0.0475]}
      - {size_m: [1.30, 0.075, 0.005], pos_m: [0, -0.5377, 0.0475]}
  - id: upper_case
    type: upper_case
    name: aluminium lid (upper case)
    material: aluminium
    mass_kg: "${upper_case_mass_kg}"
    adhesion_n: "${upper_case_sealant_n}"
    covers: inside
    blocked_by: [service_plug]
    boxes:
      - {size_m: [1.30, 1.00, 0.0015], pos_m: [0, 0, 0.24]}        # lid
      - {size_m: [1.30, 0.0015, 0.19], pos_m: [0, 0.5002, 0.145]}  # skirts down to the rim
      - {size_m: [1.30, 0.0015, 0.19], pos_m: [0, -0.5002, 0.145]}
      - {size_m: [0.0015, 1.00, 0.19], pos_m: [0.6502, 0, 0.145]}
      - {size_m: [0.0015, 1.00, 0.19], pos_m: [-0.6502, 0, 0.145]}
      - {size_m: [0.075, 1.15, 0.0015], pos_m: [0.6877, 0, 0.05075]}   # its flange, on the lower case's
      - {size_m: [0.075, 1.15, 0.0015], pos_m: [-0.6877, 0, 0.05075]}
      - {size_m: [1.30, 0.075, 0.0015], pos_m: [0, 0.5377, 0.05075]}
      - {size_m: [1.30, 0.075, 0.0015], pos_m: [0, -0.5377, 0.05075]}
    fasteners:
      # around the flange, 60 mm outside the skirt
      - {kind: bolt, thread: M6, axis: "+z", perimeter: {center_m: [0, 0, 0.0515], size_m: [1.4204, 1.1204], per_side: [6, 4]}}
      - kind: bolt
        thread: M6
        axis: "+z"
        positions_m: [[-0.42, 0.06, 0.2408], [-0.28, 0.06, 0.2408], [-0.42, -0.06, 0.2408], [-0.28, -0.06, 0.2408]]
  - id: service_plug
    type: service_plug
    name: service disconnect
    material: plastic
    mass_kg: 0.3
    parent: upper_case
    grasp: none
    boxes: [{size_m: [0.08, 0.06, 0.04], pos_m: [-0.35, 0.0, 0.2608]}]
    fasteners: [{kind: connector, thread: null, axis: "+z", positions_m: [[-0.35, 0.0, 0.2808]]}]
  - id: stack_link_bus_bar
    type: bus_bar
    name: inter-stack HV link bus bar
    material: copper
    parent: lower_case
    boxes: [{size_m: [0.025, 0.30, 0.004], pos_m: [-0.065, 0.0, 0.122]}]
    fasteners: [{kind: nut, thread: M8, axis: "+z", positions_m: [[-0.065, 0.13, 0.124], [-0.065, -0.13, 0.124]]}]
  - id: link_support
    type: bracket
    name: HV link support bracket
    material: plastic
    mass_kg: 0.15
    parent: lower_case
    boxes: [{size_m: [0.03, 0.04, 0.115], pos_m: [-0.065, 0.0, 0.0625]}]
  - id: bms_board
    type: controller
    name: battery management system (BMS) master board
    material: pcb
    mass_kg: 0.9
    parent: lower_case
    boxes: [{size_m: [0.22, 0.16, 0.035], pos_m: [-0.38, 0.24, 0.0225]}]
    fasteners:
      - {kind: screw, thread: M5, axis: "+z", positions_m: [[-0.48, 0.17, 0.04], [-0.28, 0.17, 0.04], [-0.28, 0.31, 0.04], [-0.48, 0.31, 0.04]]}
      - {kind: connector, thread: null, axis: "+x", positions_m: [[-0.27, 0.20, 0.025], [-0.27, 0.28, 0.025]]}
  - id: junction_box_cover
    type: cover
    name: junction box cover
    material: plastic
    mass_kg: 0.3
    parent: junction_box
    boxes: [{size_m: [0.20, 0.16, 0.004], pos_m: [-0.38, -0.24, 0.107]}]
    fasteners: [{kind: clip, thread: null, axis: "+z", positions_m: [[-0.47, -0.31, 0.109], [-0.29, -0.31, 0.109], [-0.29, -0.17, 0.109], [-0.47, -0.17, 0.109]]}]
  - id: junction_box
    type: junction_box
    name: junction box (contactors, pre-charge, current sensor, fuse)
    material: composite
    mass_kg: 2.8
    parent: lower_case
    blocked_by: [junction_box_cover]
    boxes: [{size_m: [0.20, 0.16, 0.10], pos_m: [-0.38, -0.24, 0.055]}]
    fasteners:
      - {kind: nut, thread: M6, axis: "+z", positions_m: [[-0.49, -0.33, 0.012], [-0.27, -0.33, 0.012], [-0.27, -0.15, 0.012], [-0.49, -0.15, 0.012]]}
      - {kind: connector, thread: null, axis: "+x", positions_m: [[-0.28, -0.24, 0.06]]}
benchmark_targets:
  unbolt: [stack_lh.bb02.b01, stack_lh.bb02.b02, stack_lh.bb03.b01, stack_lh.bb03.b02, stack_lh.bb04.b01,
           stack_lh.bb04.b02, stack_lh.bb05.b01, stack_lh.bb05.b02, stack_lh.bb06.b01, stack_lh.frame.n02]
  remove_part: [stack_rh.bus_bar_cover, stack_lh.bb02, stack_lh.bb03, stack_lh.bb04]
  sort: [stack_lh.m01, stack_lh.m02, stack_lh.m03, stack_lh.m04, stack_lh.m05, stack_lh.m06]
  cut: [stack_rh.m05.cover, stack_rh.m06.cover, stack_rh.m07.cover, stack_rh.m08.cover]
