# A straight 12 m corridor with a side room through a door halfway along.
name: corridor
rooms:
  - { id: corridor, kind: hallway, rect: [0, 0, 12, 1.6] }
  - { id: side, kind: office, rect: [5, 1.6, 8, 4.6] }
doors:
  - { kind: door, center: [6.5, 1.6], width: 0.9, axis: x }
objects:
  - { class: sink, position: [11.3, 0.8] }
  - { class: chair, position: [6.5, 3.8] }
start: { position: [0.6, 0.8], heading_deg: 0 }
