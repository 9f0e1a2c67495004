from sdf import *

trunk = cylinder(0.2, 1.5)

leaves = sphere(0.8, (0, 1.5, 0)) - cylinder(0.2, 1.5)

tree = trunk | leaves
tree.save('out.stl')
