"""Run by ParaView's pvbatch (under xvfb-run): loads RUN.xdmf with ParaView's
own XDMF reader, prints per sampled time step the cell and point counts and
the tension range it read as JSON, and renders one frame, the tether
coloured by tension, to PNG.
   pvbatch xdmf_pvbatch.py RUN.xdmf OUT.png"""
import json
import sys

from paraview.simple import (ColorBy, GetActiveViewOrCreate, Render, ResetCamera, SaveScreenshot, Show,
                             XDMFReader, servermanager)

reader = XDMFReader(FileNames=[sys.argv[1]])
reader.UpdatePipelineInformation()
times = list(reader.TimestepValues)
out = []
for t in (times[0], times[len(times) // 2], times[-1]):
    reader.UpdatePipeline(t)
    tether = servermanager.Fetch(reader).GetBlock(0)
    lo, hi = tether.GetCellData().GetArray("tension").GetRange()
    out.append({"time": t, "cells": tether.GetNumberOfCells(), "points": tether.GetNumberOfPoints(),
                "tension": [lo, hi], "velocity": tether.GetPointData().GetArray("velocity") is not None,
                "xyz": [list(tether.GetPoint(k)) for k in range(tether.GetNumberOfPoints())]})
view = GetActiveViewOrCreate("RenderView")
view.ViewSize = [800, 400]
view.ViewTime = times[len(times) // 2]
display = Show(reader, view)
ColorBy(display, ("CELLS", "tension"))
display.SetScalarBarVisibility(view, True)
display.LineWidth = 4.0
ResetCamera(view)
Render(view)
SaveScreenshot(sys.argv[2], view)
print(json.dumps({"times": len(times), "steps": out}))
