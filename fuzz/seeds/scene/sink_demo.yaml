# The paper's demonstration house: "exit the closet, go straight to the
# double doors, turn right, and find the nearest sink". A closet opens onto a
# hallway; double doors at its end lead to a landing; the bathroom with two
# sinks is to the right; a look-alike glass door leads to a laundry.
name: sink_demo
rooms:
  - { id: closet,   kind: closet,   rect: [0, 0, 2.5, 2.5] }
  - { id: hall,     kind: hallway,  rect: [2.5, 0.4, 10.5, 2.0] }
  - { id: landing,  kind: foyer,    rect: [10.5, -2.0, 13.5, 4.5] }
  - { id: bath,     kind: bathroom, rect: [13.5, -2.0, 17.5, 1.5] }
  - { id: laundry,  kind: laundry,  rect: [13.5, 1.5, 17.5, 4.5] }
  - { id: bedroom,  kind: bedroom,  rect: [2.5, 2.0, 10.5, 6.0] }
doors:
  - { kind: door,         center: [2.5, 1.2],  width: 0.9, axis: y }
  - { kind: double_doors, center: [10.5, 1.2], width: 1.5, axis: y }
  - { kind: door,         center: [13.5, -0.2], width: 0.9, axis: y }
  - { kind: glass_door,   center: [13.5, 3.0], width: 0.9, axis: y }
  - { kind: wooden_door,  center: [6.0, 2.0],  width: 0.9, axis: x }
objects:
  - { class: cabinet, position: [0.6, 1.9] }
  - { class: painting, position: [6.0, 0.6] }
  - { class: plant,    position: [11.0, 3.9] }
  - { class: sink,     position: [16.9, -1.4] }
  - { class: sink,     position: [16.9, 0.9] }
  - { class: toilet,   position: [14.3, -1.5] }
  - { class: mirror,   position: [17.2, -0.3] }
  - { class: washer,   position: [16.8, 3.9] }
  - { class: sink,     position: [15.0, 4.0] }
  - { class: bed,      position: [8.5, 4.5] }
start: { position: [1.2, 1.2], heading_deg: 0 }
