#!/usr/bin/env python3
"""A picture of where a mesh leaves its geometry: the surface that `meshcheck --surface PART.stl
--surface-vtk D.vtp` wrote, coloured by each vertex's distance to the mesh's wall in voxels
(blue on the wall, red a voxel or more off it), seen from two sides, as one PNG.

VTK renders through OpenGL, so it needs a display; on a machine without one run it under
xvfb-run (Debian package xvfb):

    xvfb-run -a /usr/bin/python3 bench/surface_distance_picture.py D.vtp --voxel V -o out.png
"""
import argparse
import sys

import vtk


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("vtp", help="the surface meshcheck --surface-vtk wrote")
    ap.add_argument("--voxel", type=float, required=True, help="voxel size of the field [world units]")
    ap.add_argument("--range", type=float, default=1.0, help="voxels at the red end of the scale (default 1)")
    ap.add_argument("--views", default="1,1,2;-1,1,-2", help="camera directions, x,y,z;x,y,z (default two)")
    ap.add_argument("--size", default="640,500", help="pixels of each view, w,h")
    ap.add_argument("-o", "--output", required=True, help="PNG to write")
    args = ap.parse_args()
    if not args.voxel > 0 or not args.range > 0:
        ap.error("--voxel and --range must be positive")

    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(args.vtp)
    reader.Update()
    surface = reader.GetOutput()
    distance = surface.GetPointData().GetArray("distance_to_wall")
    if surface.GetNumberOfCells() == 0 or distance is None:
        sys.exit("%s: no surface with a distance_to_wall array (write it with meshcheck --surface-vtk)" % args.vtp)
    # In voxels, so the scale reads against the half-voxel bound.
    scaled = vtk.vtkDoubleArray()
    scaled.SetName("voxels")
    for i in range(distance.GetNumberOfTuples()):
        scaled.InsertNextValue(distance.GetTuple1(i) / args.voxel)
    surface.GetPointData().SetScalars(scaled)

    lut = vtk.vtkLookupTable()
    lut.SetHueRange(0.667, 0.0)
    lut.SetNanColor(0.6, 0.6, 0.6, 1.0)
    lut.Build()
    w, h = (int(x) for x in args.size.split(","))
    views = [[float(x) for x in v.split(",")] for v in args.views.split(";")]
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(w * len(views), h)
    for k, direction in enumerate(views):
        mapper = vtk.vtkPolyDataMapper()
        mapper.SetInputData(surface)
        mapper.SetScalarRange(0, args.range)
        mapper.SetLookupTable(lut)
        actor = vtk.vtkActor()
        actor.SetMapper(mapper)
        renderer = vtk.vtkRenderer()
        renderer.SetViewport(k / len(views), 0, (k + 1) / len(views), 1)
        renderer.SetBackground(1, 1, 1)
        renderer.AddActor(actor)
        if k == len(views) - 1:
            bar = vtk.vtkScalarBarActor()
            bar.SetLookupTable(lut)
            bar.SetTitle("voxels")
            bar.SetNumberOfLabels(5)
            bar.SetWidth(0.12)
            for text in (bar.GetTitleTextProperty(), bar.GetLabelTextProperty()):
                text.SetColor(0, 0, 0)
                text.ShadowOff()
                text.ItalicOff()
            renderer.AddActor2D(bar)
        camera = renderer.GetActiveCamera()
        camera.SetFocalPoint(0, 0, 0)
        camera.SetPosition(*direction)
        camera.SetViewUp(0, 1, 0)
        renderer.ResetCamera()
        camera.Zoom(1.35)
        window.AddRenderer(renderer)
    window.Render()
    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.Update()
    png = vtk.vtkPNGWriter()
    png.SetFileName(args.output)
    png.SetInputConnection(grab.GetOutputPort())
    png.Write()


if __name__ == "__main__":
    main()
