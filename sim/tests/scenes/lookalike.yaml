# A room whose plain door is close and whose double doors are far away.
name: lookalike
rooms:
  - { id: room, kind: living_room, rect: [0, 0, 6, 4] }
  - { id: hall, kind: hallway, rect: [6, 0, 9, 4] }
  - { id: kitchen, kind: kitchen, rect: [0, 4, 6, 8] }
doors:
  - { kind: door, center: [6, 1.0], width: 0.9, axis: y }
  - { kind: double_doors, center: [3, 4], width: 1.5, axis: x }
objects:
  - { class: sofa, position: [2, 1.5] }
start: { position: [4.0, 1.0], heading_deg: 0 }
