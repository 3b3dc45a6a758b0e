"use strict";
// Zone maps and strip charts.
