"use strict";
// The 3D view of the cell (three.js): filled in by scene.js.
