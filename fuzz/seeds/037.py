from sdf import *

cube = box(1)

spheres = sphere(0.1).translate((-0.5, -0.5, -0.5)) | \
          sphere(0.1).translate((-0.5, -0.5, 0.5)) | \
          sphere(0.1).translate((-0.5, 0.5, -0.5)) | \
          sphere(0.1).translate((-0.5, 0.5, 0.5)) | \
          sphere(0.1).translate((0.5, -0.5, -0.5)) | \
          sphere(0.1).translate((0.5, -0.5, 0.5)) | \
          sphere(0.1).translate((0.5, 0.5, -0.5)) | \
          sphere(0.1).translate((0.5, 0.5, 0.5))

result = cube | spheres

result.save('out.stl')
