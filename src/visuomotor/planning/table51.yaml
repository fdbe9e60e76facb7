# Thesis Table 5.1 as step templates: the pack-to-module sequence of a front module stack (28 steps; levels
# M = manual, S-At = semi-autonomous, At = autonomous). A template does not name parts: its actions select
# targets from the pack model by component type and fastener kind, so any pack description gets its own plan
# (a template that selects nothing in a pack is listed as "not in this pack").
#
# actions:   skill   unbolt | remove_part | sort | cut | manual (the operator does it by hand)
#            fasteners: {of: [component types], kind: [fastener kinds], stack: any | none}  — one task per fastener
#            components: {type: [component types], stack: any | none}                    — one task per component
#            assist: stage   (S-At: the operator lays the part on the staging fixture, the robot does the rest)
#            expected_s: planning estimate of the robot's time per target (s of simulated time; the cell
#                        benchmark's nominal means: unbolt ≈ 38 s, remove_part ≈ 52 s, sort ≈ 78 s, cut ≈ 38 s)
#            manual_s: the operator's time per target (s), by hand or to finish a failed automatic attempt
#            force_limit_n: the task force limit (the thesis' 40 N unless stated)
# after_children: the step's components come off only after every part they carry (the emptied stack frame)
# goal:      modules (default: a pack taken apart to sorted modules) or cells (module-level steps 26-28)
thesis_counts: {M: 10, S-At: 13, At: 5}
steps:
  - step: 1
    name: remove service-plug retainer
    group: top case
    level: M
    actions:
      - {skill: manual, fasteners: {of: [service_plug]}, manual_s: 20}
      - {skill: manual, components: {type: [service_plug]}, manual_s: 30}
  - step: 2
    name: remove upper-case bolts & lift top case
    group: top case
    level: At
    actions:
      - {skill: unbolt, fasteners: {of: [upper_case]}, expected_s: 38, manual_s: 40}
      - {skill: remove_part, components: {type: [upper_case]}, expected_s: 60, manual_s: 90}
  - step: 3
    name: remove battery-controller mounting bolts
    group: battery controller
    level: S-At
    actions:
      - {skill: unbolt, fasteners: {of: [controller], kind: [bolt, nut, screw]}, expected_s: 38, manual_s: 40}
  - step: 4
    name: disconnect harness connectors & remove battery controller
    group: battery controller
    level: M
    actions:
      - {skill: manual, fasteners: {of: [controller], kind: [connector, clip]}, manual_s: 30}
      - {skill: manual, components: {type: [controller]}, manual_s: 45}
  - step: 5
    name: disconnect interlock-circuit harness & heater harness connectors
    group: battery controller
    level: M
    actions:
      - {skill: manual, fasteners: {of: [harness, heater], kind: [connector]}, manual_s: 30}
  - step: 6
    name: remove mounting nuts & front-stack connecting bus bar
    group: battery controller
    level: S-At
    actions:
      - {skill: unbolt, fasteners: {of: [bus_bar], kind: [nut], stack: none}, expected_s: 38, manual_s: 40}
      - {skill: remove_part, components: {type: [bus_bar], stack: none}, expected_s: 52, manual_s: 40}
  - step: 7
    name: remove battery member pipe
    group: battery controller
    level: S-At
    actions:
      - {skill: unbolt, fasteners: {of: [member]}, expected_s: 38, manual_s: 40}
      - {skill: remove_part, components: {type: [member]}, expected_s: 52, manual_s: 60}
  - step: 8
    name: remove junction-box cover
    group: battery controller
    level: M
    actions:
      - {skill: manual, fasteners: {of: [cover], kind: [clip, connector]}, manual_s: 15}
      - {skill: manual, components: {type: [cover]}, manual_s: 30}
  - step: 9
    name: remove central bus-bar bolts and central bus bar
    group: junction box & harnesses
    level: S-At
    actions:
      - {skill: unbolt, fasteners: {of: [central_bus_bar]}, expected_s: 38, manual_s: 40}
      - {skill: remove_part, components: {type: [central_bus_bar]}, expected_s: 52, manual_s: 40}
  - step: 10
    name: remove current-sensor bus-bar mounting bolt
    group: junction box & harnesses
    level: S-At
    actions:
      - {skill: unbolt, fasteners: {of: [current_sensor_bus_bar]}, expected_s: 38, manual_s: 40}
  - step: 11
    name: remove switch-bracket mounting bolts
    group: junction box & harnesses
    level: S-At
    actions:
      - {skill: unbolt, fasteners: {of: [switch_bracket]}, expected_s: 38, manual_s: 40}
  - step: 12
    name: invert switch bracket, disconnect harnesses & remove bracket
    group: junction box & harnesses
    level: M
    actions:
      - {skill: manual, components: {type: [switch_bracket]}, manual_s: 90}
  - step: 13
    name: remove HV harness bolts & HV harnesses
    group: junction box & harnesses
    level: S-At
    actions:
      - {skill: unbolt, fasteners: {of: [harness]}, expected_s: 38, manual_s: 40}
      - {skill: remove_part, components: {type: [harness]}, expected_s: 52, manual_s: 60}
  - step: 14
    name: disconnect voltage & temperature sensor harnesses
    group: junction box & harnesses
    level: M
    actions:
      - {skill: manual, fasteners: {of: [sensor_harness]}, manual_s: 30}
  - step: 15
    name: remove junction-box mounting nuts & junction box
    group: junction box & harnesses
    level: M
    actions:
      - {skill: manual, fasteners: {of: [junction_box]}, manual_s: 30}
      - {skill: manual, components: {type: [junction_box]}, manual_s: 60}
  - step: 16
    name: disconnect harness connectors from heater and heater relay unit
    group: junction box & harnesses
    level: M
    actions:
      - {skill: manual, fasteners: {of: [heater_relay]}, manual_s: 30}
  - step: 17
    name: remove heater & heater-relay mounting nuts
    group: heaters
    level: S-At
    actions:
      - {skill: unbolt, fasteners: {of: [heater, heater_relay], kind: [bolt, nut, screw]}, expected_s: 38, manual_s: 40}
  - step: 18
    name: remove heater controller unit & heaters
    group: heaters
    level: M
    actions:
      - {skill: manual, components: {type: [heater, heater_relay]}, manual_s: 45}
  - step: 19
    name: remove stack mounting nuts
    group: heaters / stack
    level: At
    actions:
      - {skill: unbolt, fasteners: {of: [stack_frame]}, expected_s: 38, manual_s: 40}
  - step: 20
    name: extract module stack
    group: heaters / stack
    level: At
    after_children: true
    actions:
      - {skill: remove_part, components: {type: [stack_frame]}, expected_s: 60, manual_s: 120}
  - step: 21
    name: remove bus-bar cover
    group: front module stack(s)
    level: M
    actions:
      - {skill: manual, fasteners: {of: [bus_bar_cover, terminal_cover]}, manual_s: 10}
      - {skill: manual, components: {type: [bus_bar_cover]}, manual_s: 30}
  - step: 22
    name: remove bus-bar terminal mounting bolts & screws
    group: front module stack(s)
    level: S-At
    actions:
      - {skill: unbolt, fasteners: {of: [bus_bar], stack: any}, expected_s: 38, manual_s: 30}
      - {skill: remove_part, components: {type: [bus_bar], stack: any}, expected_s: 52, manual_s: 20}
      - {skill: remove_part, components: {type: [terminal_cover]}, expected_s: 52, manual_s: 20}
  - step: 23
    name: remove end-plate bolts
    group: front module stack(s)
    level: At
    actions:
      - {skill: unbolt, fasteners: {of: [end_plate]}, expected_s: 38, manual_s: 40}
  - step: 24
    name: remove end plate
    group: front module stack(s)
    level: S-At
    actions:
      - {skill: remove_part, components: {type: [end_plate]}, expected_s: 52, manual_s: 40}
  - step: 25
    name: electrical test & sort modules
    group: front module stack(s)
    level: S-At
    actions:
      - {skill: sort, components: {type: [module]}, assist: stage, expected_s: 78, manual_s: 120}
  - step: 26
    name: separate module cover
    group: module
    level: S-At
    goal: cells
    actions:
      - {skill: cut, components: {type: [module_cover]}, expected_s: 38, manual_s: 300}
  - step: 27
    name: glue separation
    group: module
    level: At
    goal: cells
    actions:
      - {skill: manual, components: {type: [glue_joint]}, manual_s: 120}
  - step: 28
    name: separate cell tabs from terminal assembly
    group: module
    level: S-At
    goal: cells
    actions:
      - {skill: manual, components: {type: [cell_tab]}, manual_s: 120}
