name: bad
rooms:
  - { id: a, kind: bedroom, rect: [0, 0, 4, 4] }
objects:
  - { class: sofa_bed, position: [2, 2] }
