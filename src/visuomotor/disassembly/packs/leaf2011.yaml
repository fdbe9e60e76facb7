# Nissan Leaf 2011 (ZE0) 24 kWh traction battery, AESC modules — a pack description for visuomotor.
#
# Frame: origin at the centre of the lower-case floor, x to the vehicle front, y to the left, z up (metres).
# Values marked "uncertain" are parameters: override them with `--param NAME=VALUE` (CLI) or
# `load_pack("leaf2011", {"parameters.NAME": VALUE})`.
#
# Sources of the facts: 48 modules of 303 × 223 × 35 mm, 4 cells each (2s2p), 7.5 V nominal, 3.8 kg; 192 cells of
# 32.5 Ah, 787 g; pack 294 kg, 24 kWh, 360 V nominal; two front stacks of 12 modules standing on edge and a rear
# stack of 24 lying flat (thesis §5.1); the service-manual vocabulary (upper/lower case, service plug, Li-ion
# battery controller, junction box, heaters, battery member pipe, stack end plates, bus bars and bus-bar cover);
# upper case held by 10 mm bolts on its edges and around the service disconnect.
# Not published and therefore modelled (uncertain): every position below, the rear stack as one pile (the real
# rear section is lower than 24 flat modules; the thesis' count and orientation are kept), fastener sizes other
# than the upper case's, masses of the non-module parts, the cell dimensions.
name: leaf2011
title: Nissan Leaf 2011 (ZE0) 24 kWh pack, AESC
description: >-
  48 AESC LMO pouch-cell modules (2s2p), two front stacks of 12 standing on edge and a rear stack of 24 lying
  flat; upper case bolted on its perimeter; battery controller, junction box, heaters and member pipe at the front.
frame: origin at the centre of the lower-case floor; x to the vehicle front, y to the left, z up
mass_kg: 294
published_envelope_m: [1.5705, 1.188, 0.2649]
parameters:
  module_mass_kg: 3.8            # ±0.1 (sellers' 8.4 lb)
  module_resistance_ohm: 0.0026  # DC internal resistance of a new module (uncertain)
  cell_thickness_m: 0.0075       # uncertain (6–8 mm circulates)
  upper_case_mass_kg: 18.0       # steel sheet lid (uncertain)
  upper_case_sealant_n: 0.0      # gasket adhesion on lifting (0: a clean gasket)
  stack_bolt_thread_engaged_m: 0.016
  end_plate_mass_kg: 1.9
  stack_bracket_m: 0.065         # how far the front stacks' mounting brackets stand out (uncertain; a socket
                                 # needs ~50 mm of clearance from the end plate)
cell_types:
  aesc_32ah:
    size_m: [0.290, 0.216, "${cell_thickness_m}"]
    mass_kg: 0.787
    capacity_ah: 32.5
    nominal_voltage_v: 3.75
    chemistry: LiMn2O4 blend (AESC laminated pouch)
module_types:
  aesc_gen1:
    size_m: [0.303, 0.223, 0.035]   # length, width, thickness
    mass_kg: "${module_mass_kg}"
    cell_type: aesc_32ah
    series: 2
    parallel: 2
    nominal_voltage_v: 7.5
    capacity_ah: 65.0
    internal_resistance_ohm: "${module_resistance_ohm}"
    terminal_face: "+width"
    terminal_spacing_m: 0.2
    cover_mass_kg: 0.22
    cover_thickness_m: 0.0008
electrical:
  soc_min: 0.15
  soc_max: 0.6
  soh_mean: 0.78
  soh_std: 0.08
  defect_rate: 0.04
stacks:
  - id: front_lh
    module_type: aesc_gen1
    count: 12
    center_m: [0.33, 0.27, 0.1265]     # on 10 mm rails above the 5 mm floor
    stacking_axis: "+x"
    module_axes: {length: "+y", width: "+z", thickness: "+x"}   # standing on edge, terminals up
    end_plate:
      thickness_m: 0.012
      mass_kg: "${end_plate_mass_kg}"
      bolts: {thread: M8, engaged_length_m: "${stack_bolt_thread_engaged_m}"}
    mounting: {kind: nut, thread: M8, engaged_length_m: 0.012, count: 4, bracket_m: "${stack_bracket_m}"}
    bus_bars: {bolts: {thread: M6, engaged_length_m: 0.008, tightening_torque_nm: 5.5}}
    bus_bar_cover: {thickness_m: 0.004, material: plastic, fastener: clip}
    frame_blocked_by: [heater_lh, front_stack_bus_bar, battery_member_pipe]
  - id: front_rh
    module_type: aesc_gen1
    count: 12
    center_m: [0.33, -0.27, 0.1265]
    stacking_axis: "+x"
    module_axes: {length: "+y", width: "+z", thickness: "+x"}
    end_plate:
      thickness_m: 0.012
      mass_kg: "${end_plate_mass_kg}"
      bolts: {thread: M8, engaged_length_m: "${stack_bolt_thread_engaged_m}"}
    mounting: {kind: nut, thread: M8, engaged_length_m: 0.012, count: 4, bracket_m: "${stack_bracket_m}"}
    bus_bars: {bolts: {thread: M6, engaged_length_m: 0.008, tightening_torque_nm: 5.5}}
    bus_bar_cover: {thickness_m: 0.004, material: plastic, fastener: clip}
    frame_blocked_by: [heater_rh, front_stack_bus_bar, battery_member_pipe]
  - id: rear
    module_type: aesc_gen1
    count: 24
    center_m: [-0.55, 0.0, 0.4485]     # the pile stands on its fixed end frame on the floor
    stacking_axis: "+z"
    module_axes: {length: "-y", width: "+x", thickness: "+z"}   # lying flat, terminals to the front
    end_plate:
      thickness_m: 0.012
      mass_kg: "${end_plate_mass_kg}"
      bolts: {thread: M8, engaged_length_m: "${stack_bolt_thread_engaged_m}"}
    mounting: {kind: nut, thread: M10, engaged_length_m: 0.015, count: 4}
    bus_bars: {bolts: {thread: M6, engaged_length_m: 0.008, tightening_torque_nm: 5.5}}
    bus_bar_cover: {thickness_m: 0.004, material: plastic, fastener: clip}
components:
  - id: lower_case
    type: lower_case
    name: battery pack lower case
    material: steel
    boxes:
      - {size_m: [1.5705, 1.188, 0.005], pos_m: [0, 0, 0.0025]}
      - {size_m: [0.004, 1.188, 0.045], pos_m: [0.7833, 0, 0.0275]}
      - {size_m: [0.004, 1.188, 0.045], pos_m: [-0.7833, 0, 0.0275]}
      - {size_m: [1.5705, 0.004, 0.045], pos_m: [0, 0.592, 0.0275]}
      - {size_m: [1.5705, 0.004, 0.045], pos_m: [0, -0.592, 0.0275]}
      # the rim flange the upper case is bolted down on (75 mm wide, outside the walls; its width is modelled so
      # that a vertical socket and the wrist above it clear the upper case's skirt)
      - {size_m: [0.075, 1.338, 0.005], pos_m: [0.8228, 0, 0.0475]}
      - {size_m: [0.075, 1.338, 0.005], pos_m: [-0.8228, 0, 0.0475]}
      - {size_m: [1.5705, 0.075, 0.005], pos_m: [0, 0.6315, 0.0475]}
      - {size_m: [1.5705, 0.075, 0.005], pos_m: [0, -0.6315, 0.0475]}
      # the two terminal posts the front-stack connecting bus bar rests on (its nuts' studs stand on them): without
      # them the unbolted bar falls to the floor of the case
      - {size_m: [0.025, 0.025, 0.235], pos_m: [0.085, 0.115, 0.1225]}
      - {size_m: [0.025, 0.025, 0.235], pos_m: [0.085, -0.115, 0.1225]}
  - id: upper_case
    type: upper_case
    name: battery pack upper case
    material: steel
    mass_kg: "${upper_case_mass_kg}"
    adhesion_n: "${upper_case_sealant_n}"
    covers: inside
    blocked_by: [service_plug]
    boxes:
      - {size_m: [1.185, 1.188, 0.0012], pos_m: [0.1925, 0, 0.2655]}    # front lid
      - {size_m: [0.385, 1.188, 0.0012], pos_m: [-0.5925, 0, 0.905]}    # rear hump top
      - {size_m: [0.0012, 1.188, 0.64], pos_m: [-0.4, 0, 0.585]}        # hump front wall
      - {size_m: [1.5705, 0.0012, 0.215], pos_m: [0, 0.594, 0.1575]}    # skirts
      - {size_m: [1.5705, 0.0012, 0.215], pos_m: [0, -0.594, 0.1575]}
      - {size_m: [0.0012, 1.188, 0.215], pos_m: [0.7853, 0, 0.1575]}
      - {size_m: [0.0012, 1.188, 0.855], pos_m: [-0.7853, 0, 0.4775]}
      - {size_m: [0.075, 1.338, 0.0012], pos_m: [0.8228, 0, 0.0506]}    # its flange, on the lower case's
      - {size_m: [0.075, 1.338, 0.0012], pos_m: [-0.8228, 0, 0.0506]}
      - {size_m: [1.5705, 0.075, 0.0012], pos_m: [0, 0.6315, 0.0506]}
      - {size_m: [1.5705, 0.075, 0.0012], pos_m: [0, -0.6315, 0.0506]}
    fasteners:
      # around the flange, 60 mm outside the skirt (a socket tool's housing and the arm's wrist clear it)
      - {kind: bolt, thread: M6, axis: "+z", perimeter: {center_m: [0, 0, 0.0512], size_m: [1.6906, 1.308], per_side: [5, 3]}}
      - kind: bolt
        thread: M6
        axis: "+z"
        positions_m: [[0.20, 0.14, 0.2661], [0.32, 0.14, 0.2661], [0.44, 0.14, 0.2661],
                      [0.20, -0.04, 0.2661], [0.32, -0.04, 0.2661], [0.44, -0.04, 0.2661]]
  - id: service_plug
    type: service_plug
    name: service plug (HV disconnect) and retainer
    material: plastic
    mass_kg: 0.45
    parent: upper_case
    grasp: none
    boxes: [{size_m: [0.09, 0.07, 0.05], pos_m: [0.32, 0.05, 0.291]}]
    fasteners: [{kind: connector, thread: null, axis: "+z", positions_m: [[0.32, 0.05, 0.316]]}]
  - id: battery_controller
    type: controller
    name: Li-ion battery controller (LBC)
    material: pcb
    mass_kg: 1.2
    parent: lower_case
    boxes: [{size_m: [0.10, 0.22, 0.05], pos_m: [0.68, 0.30, 0.030]}]
    fasteners:
      - {kind: bolt, thread: M6, axis: "+z", positions_m: [[0.645, 0.205, 0.055], [0.715, 0.205, 0.055], [0.715, 0.395, 0.055], [0.645, 0.395, 0.055]]}
      - {kind: connector, thread: null, axis: "+x", positions_m: [[0.73, 0.28, 0.035], [0.73, 0.34, 0.035]]}
  - id: junction_box_cover
    type: cover
    name: junction box cover
    material: plastic
    mass_kg: 0.35
    parent: junction_box
    boxes: [{size_m: [0.11, 0.24, 0.004], pos_m: [0.68, -0.30, 0.117]}]
    fasteners: [{kind: clip, thread: null, axis: "+z", positions_m: [[0.64, -0.40, 0.119], [0.72, -0.40, 0.119], [0.72, -0.20, 0.119], [0.64, -0.20, 0.119]]}]
  - id: junction_box
    type: junction_box
    name: junction box (relays, current sensor, fuse)
    material: composite
    mass_kg: 3.5
    parent: lower_case
    blocked_by: [junction_box_cover]
    boxes: [{size_m: [0.11, 0.24, 0.11], pos_m: [0.68, -0.30, 0.060]}]
    fasteners:
      - {kind: nut, thread: M6, axis: "+z", positions_m: [[0.615, -0.43, 0.012], [0.745, -0.43, 0.012], [0.745, -0.17, 0.012], [0.615, -0.17, 0.012]]}
      - {kind: connector, thread: null, axis: "+x", positions_m: [[0.735, -0.30, 0.06]]}
  - id: front_stack_bus_bar
    type: bus_bar
    name: front stack connecting bus bar
    material: copper
    parent: lower_case
    boxes: [{size_m: [0.03, 0.26, 0.004], pos_m: [0.085, 0.0, 0.242]}]
    fasteners: [{kind: nut, thread: M8, axis: "+z", positions_m: [[0.085, 0.115, 0.244], [0.085, -0.115, 0.244]]}]
  - id: battery_member_pipe
    type: member
    name: battery member pipe (cross member)
    material: steel
    mass_kg: 2.2
    parent: lower_case
    boxes: [{size_m: [0.03, 1.0, 0.03], pos_m: [0.585, 0.0, 0.225]}]
    fasteners: [{kind: bolt, thread: M8, axis: "+z", positions_m: [[0.585, 0.48, 0.240], [0.585, -0.48, 0.240]]}]
  - id: heater_lh
    type: heater
    name: battery heater LH with relay
    material: composite
    mass_kg: 0.8
    parent: lower_case
    boxes: [{size_m: [0.36, 0.08, 0.03], pos_m: [0.33, 0.495, 0.020]}]
    fasteners: [{kind: nut, thread: M6, axis: "+z", positions_m: [[0.18, 0.495, 0.035], [0.48, 0.495, 0.035]]}]
  - id: heater_rh
    type: heater
    name: battery heater RH
    material: composite
    mass_kg: 0.8
    parent: lower_case
    boxes: [{size_m: [0.36, 0.08, 0.03], pos_m: [0.33, -0.495, 0.020]}]
    fasteners: [{kind: nut, thread: M6, axis: "+z", positions_m: [[0.18, -0.495, 0.035], [0.48, -0.495, 0.035]]}]
# The benchmark's targets of each skill, in a fixed order (the first one is the skill's default target).
benchmark_targets:
  unbolt: [front_lh.bb03.b01, front_lh.bb03.b02, front_lh.bb05.b01, front_lh.bb05.b02, front_lh.bb07.b01,
           front_lh.bb07.b02, front_lh.bb09.b01, front_lh.bb09.b02, front_lh.frame.n03, front_lh.frame.n04]
  remove_part: [front_rh.bus_bar_cover, front_lh.bb02, front_lh.bb04, front_lh.bb06]
  sort: [front_lh.m01, front_lh.m02, front_lh.m03, front_lh.m04, front_lh.m05, front_lh.m06]
  cut: [rear.m21.cover, rear.m22.cover, rear.m23.cover, rear.m24.cover]
