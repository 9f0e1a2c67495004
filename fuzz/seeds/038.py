from sdf import *

cube = box(1)

spheres_corners = sphere(0.1).translate((-0.5, -0.5, -0.5)) | \
                  sphere(0.1).translate((-0.5, -0.5, 0.5)) | \
                  sphere(0.1).translate((-0.5, 0.5, -0.5)) | \
                  sphere(0.1).translate((-0.5, 0.5, 0.5)) | \
                  sphere(0.1).translate((0.5, -0.5, -0.5)) | \
                  sphere(0.1).translate((0.5, -0.5, 0.5)) | \
                  sphere(0.1).translate((0.5, 0.5, -0.5)) | \
                  sphere(0.1).translate((0.5, 0.5, 0.5))

spheres_faces = sphere(0.1).translate((-0.5, 0, 0)) | \
                sphere(0.1).translate((0.5, 0, 0)) | \
                sphere(0.1).translate((0, -0.5, 0)) | \
                sphere(0.1).translate((0, 0.5, 0)) | \
                sphere(0.1).translate((0, 0, -0.5)) | \
                sphere(0.1).translate((0, 0, 0.5))

result = cube | spheres_corners | spheres_faces

result.save('out.stl')
