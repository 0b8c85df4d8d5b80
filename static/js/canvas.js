// Draws the market and one simulation snapshot on a <canvas> (see docs/contracts.md for
// the map_geometry and snapshot schemas). World coordinates are metres with y up; the
// canvas has y down, so every point goes through toCanvas().

export const COLORS = Object.freeze({
  floor: "#e4e4e4",
  wall: "#333333",
  stall: "#8a8f98",
  shop: "#6c757d",
  gate: "#868e96",
  goal: "#2f9e44",
  pedestrian: "#444c5c",
  dwelling: "#9aa0aa",
  heading: "#ffffff",
  robot: "#2d8643",
  robotEdge: "#123d1c",
  path: "#2f9e44",
  personal: "rgba(255, 110, 0, 0.40)",
  social: "rgba(255, 190, 0, 0.22)",
  cone: "rgba(0, 140, 255, 0.28)",
  opponent: "#e03131",
  principal: "#c92a2a",
  hud: "#212529",
  urgent: "#e03131",
});

const MARGIN_PX = 8;

export class MarketRenderer {
  /** @param {HTMLCanvasElement} canvas */
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.map = null;
    this.scale = 1;
    this.offsetX = 0;
    this.offsetY = 0;
    // Buffer pixels per drawing unit: the page sets the device's pixel ratio so lines stay
    // sharp, and everything below is drawn in CSS pixels (width / pixelRatio wide).
    this.pixelRatio = 1;
  }

  /** Sets the static map (the WebSocket's "map" message) and fits it to the canvas. */
  setMap(map) {
    this.map = map;
    this.fit();
  }

  fit() {
    if (!this.map) return;
    const w = this.canvas.width / this.pixelRatio - 2 * MARGIN_PX;
    const h = this.canvas.height / this.pixelRatio - 2 * MARGIN_PX;
    this.scale = Math.min(w / this.map.width, h / this.map.height);
    this.offsetX = MARGIN_PX + (w - this.map.width * this.scale) / 2;
    this.offsetY = MARGIN_PX + (h - this.map.height * this.scale) / 2;
  }

  /** World metres (y up) to canvas pixels (y down). */
  toCanvas(x, y) {
    const height = this.map ? this.map.height : 0;
    return [this.offsetX + x * this.scale, this.offsetY + (height - y) * this.scale];
  }

  /** Draws the map, then the snapshot; `snapshot` may be null (map only). */
  draw(snapshot) {
    const ctx = this.ctx;
    ctx.setTransform(this.pixelRatio, 0, 0, this.pixelRatio, 0, 0);
    ctx.clearRect(0, 0, this.canvas.width / this.pixelRatio, this.canvas.height / this.pixelRatio);
    if (!this.map) return;
    this.drawMap();
    if (!snapshot) return;
    const opponents = new Set(snapshot.conflict ? snapshot.conflict.opponents : []);
    const agents = [snapshot.robot, ...snapshot.pedestrians];
    for (const agent of agents) this.drawSocialSpace(agent, agent === snapshot.robot);
    for (const agent of agents) this.drawCone(agent);
    this.drawPath(snapshot.robot.path);
    for (const ped of snapshot.pedestrians) this.drawPedestrian(ped, opponents.has(ped.id));
    this.drawRobot(snapshot.robot, snapshot.conflict !== null && snapshot.conflict !== undefined);
    if (snapshot.conflict) this.drawConflict(snapshot);
    this.drawHud(snapshot);
    this.drawn = this.drawnShapes(snapshot);
  }

  /** Where the robot and the conflict's opponents were drawn: circles in canvas pixels. */
  drawnShapes(snapshot) {
    const [rx, ry] = this.toCanvas(snapshot.robot.x, snapshot.robot.y);
    const half = (Math.hypot(snapshot.robot.length, snapshot.robot.width) / 2) * this.scale;
    const conflict = snapshot.conflict;
    const opponents = new Set(conflict ? conflict.opponents : []);
    return {
      robot: { x: rx, y: ry, r: half + 3 },
      opponents: snapshot.pedestrians.filter((p) => opponents.has(p.id)).map((p) => {
        const [px, py] = this.toCanvas(p.x, p.y);
        return { id: p.id, principal: p.id === conflict.principal, x: px, y: py,
          r: Math.max(2, p.radius * this.scale) + 4 + 3 }; // the red ring and its stroke
      }),
    };
  }

  /** drawnShapes() as boxes {id, left, top, right, bottom} in viewport (CSS) pixels. */
  drawnBoxes() {
    if (!this.drawn) return [];
    const rect = this.canvas.getBoundingClientRect();
    const sx = (rect.width * this.pixelRatio) / this.canvas.width;
    const sy = (rect.height * this.pixelRatio) / this.canvas.height;
    const box = (id, c) => ({
      id, left: rect.left + (c.x - c.r) * sx, top: rect.top + (c.y - c.r) * sy,
      right: rect.left + (c.x + c.r) * sx, bottom: rect.top + (c.y + c.r) * sy,
    });
    const opponents = this.drawn.opponents.map((o) =>
      box(o.principal ? "principal" : `opponent-${o.id}`, o));
    return [box("robot", this.drawn.robot), ...opponents];
  }

  drawMap() {
    const ctx = this.ctx;
    const m = this.map;
    const [x0, y0] = this.toCanvas(0, m.height);
    ctx.fillStyle = COLORS.floor;
    ctx.fillRect(x0, y0, m.width * this.scale, m.height * this.scale);
    ctx.fillStyle = COLORS.stall;
    for (const stall of m.stalls || []) {
      this.polygonPath(stall);
      ctx.fill();
    }
    ctx.strokeStyle = COLORS.wall;
    ctx.lineWidth = Math.max(2, 0.15 * this.scale);
    ctx.beginPath();
    for (const [[ax, ay], [bx, by]] of m.walls || []) {
      ctx.moveTo(...this.toCanvas(ax, ay));
      ctx.lineTo(...this.toCanvas(bx, by));
    }
    ctx.stroke();
    ctx.fillStyle = COLORS.shop;
    for (const shop of m.shops || []) this.dot(shop.x, shop.y, 0.12, COLORS.shop);
    for (const [gx, gy] of m.gates || []) this.dot(gx, gy, 0.2, COLORS.gate);
    if (m.robot_goal) this.target(m.robot_goal[0], m.robot_goal[1]);
  }

  polygonPath(points) {
    const ctx = this.ctx;
    ctx.beginPath();
    points.forEach(([x, y], i) => {
      const [cx, cy] = this.toCanvas(x, y);
      if (i === 0) ctx.moveTo(cx, cy);
      else ctx.lineTo(cx, cy);
    });
    ctx.closePath();
  }

  dot(x, y, radius, color) {
    const ctx = this.ctx;
    const [cx, cy] = this.toCanvas(x, y);
    ctx.fillStyle = color;
    ctx.beginPath();
    ctx.arc(cx, cy, Math.max(1.5, radius * this.scale), 0, 2 * Math.PI);
    ctx.fill();
  }

  target(x, y) {
    const ctx = this.ctx;
    const [cx, cy] = this.toCanvas(x, y);
    ctx.strokeStyle = COLORS.goal;
    ctx.lineWidth = 2;
    for (const r of [0.25, 0.5]) {
      ctx.beginPath();
      ctx.arc(cx, cy, r * this.scale, 0, 2 * Math.PI);
      ctx.stroke();
    }
  }

  /** Half-extents of an agent's body along (front) and across (side) its heading. */
  bodyExtent(agent, isRobot) {
    if (isRobot) return { front: agent.length / 2, side: agent.width / 2 };
    return { front: agent.radius, side: agent.radius };
  }

  /**
   * Personal and social spaces, turned with the agent: a radius r reaches r ahead and
   * sideways, but only r / rear_factor behind (distance behind counts rear_factor times).
   */
  drawSocialSpace(agent, isRobot) {
    const zones = agent.zones;
    if (!zones) return;
    const body = this.bodyExtent(agent, isRobot);
    const rear = zones.rear_factor || 1;
    for (const [radius, color] of [[zones.social, COLORS.social], [zones.personal, COLORS.personal]]) {
      if (!radius) continue;
      this.orientedSpacePath(agent, body.front + radius, body.front + radius / rear, body.side + radius);
      this.ctx.fillStyle = color;
      this.ctx.fill();
    }
  }

  /** A front half-ellipse (ahead, side) joined to a rear half-ellipse (behind, side). */
  orientedSpacePath(agent, ahead, behind, side) {
    const ctx = this.ctx;
    const [cx, cy] = this.toCanvas(agent.x, agent.y);
    const rotation = -agent.heading; // y flips, so angles turn the other way
    ctx.beginPath();
    ctx.ellipse(cx, cy, ahead * this.scale, side * this.scale, rotation, -Math.PI / 2, Math.PI / 2);
    ctx.ellipse(cx, cy, behind * this.scale, side * this.scale, rotation, Math.PI / 2, (3 * Math.PI) / 2);
    ctx.closePath();
  }

  /** Movement cone: a sector from the agent along its velocity (absent when slow). */
  drawCone(agent) {
    const cone = agent.zones && agent.zones.cone;
    const speed = Math.hypot(agent.vx, agent.vy);
    if (!cone || !cone.radius || speed <= 0) return;
    const ctx = this.ctx;
    const [cx, cy] = this.toCanvas(agent.x, agent.y);
    const axis = -Math.atan2(agent.vy, agent.vx);
    ctx.beginPath();
    ctx.moveTo(cx, cy);
    ctx.arc(cx, cy, cone.radius * this.scale, axis - cone.half_angle, axis + cone.half_angle);
    ctx.closePath();
    ctx.fillStyle = COLORS.cone;
    ctx.fill();
  }

  drawPath(path) {
    if (!path || path.length < 2) return;
    const ctx = this.ctx;
    ctx.save();
    ctx.strokeStyle = COLORS.path;
    ctx.lineWidth = 2;
    ctx.setLineDash([6, 4]);
    ctx.beginPath();
    path.forEach(([x, y], i) => {
      const [px, py] = this.toCanvas(x, y);
      if (i === 0) ctx.moveTo(px, py);
      else ctx.lineTo(px, py);
    });
    ctx.stroke();
    ctx.restore();
  }

  drawPedestrian(ped, isOpponent) {
    const ctx = this.ctx;
    const [cx, cy] = this.toCanvas(ped.x, ped.y);
    const r = Math.max(2, ped.radius * this.scale);
    ctx.fillStyle = ped.dwelling ? COLORS.dwelling : COLORS.pedestrian;
    ctx.beginPath();
    ctx.arc(cx, cy, r, 0, 2 * Math.PI);
    ctx.fill();
    this.headingTick(cx, cy, ped.heading, r);
    if (isOpponent) {
      ctx.strokeStyle = COLORS.opponent;
      ctx.lineWidth = 3;
      ctx.beginPath();
      ctx.arc(cx, cy, r + 4, 0, 2 * Math.PI);
      ctx.stroke();
    }
  }

  headingTick(cx, cy, heading, length) {
    const ctx = this.ctx;
    ctx.strokeStyle = COLORS.heading;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(cx, cy);
    ctx.lineTo(cx + Math.cos(heading) * length, cy - Math.sin(heading) * length);
    ctx.stroke();
  }

  drawRobot(robot, inConflict) {
    const ctx = this.ctx;
    const [cx, cy] = this.toCanvas(robot.x, robot.y);
    const l = robot.length * this.scale;
    const w = robot.width * this.scale;
    ctx.save();
    ctx.translate(cx, cy);
    ctx.rotate(-robot.heading);
    ctx.fillStyle = COLORS.robot;
    ctx.fillRect(-l / 2, -w / 2, l, w);
    ctx.strokeStyle = inConflict ? COLORS.opponent : COLORS.robotEdge;
    ctx.lineWidth = inConflict ? 3 : 1.5;
    // The outline goes round the box, not over it: on a phone the box is a few pixels
    // long and a centred red stroke would hide its green.
    const pad = ctx.lineWidth / 2;
    ctx.strokeRect(-l / 2 - pad, -w / 2 - pad, l + 2 * pad, w + 2 * pad);
    // a nose so the heading reads at a glance
    ctx.fillStyle = COLORS.heading;
    ctx.beginPath();
    ctx.moveTo(l / 2, 0);
    ctx.lineTo(l / 2 - Math.min(l, w) * 0.6, -w / 3);
    ctx.lineTo(l / 2 - Math.min(l, w) * 0.6, w / 3);
    ctx.closePath();
    ctx.fill();
    ctx.restore();
  }

  /** Lines from the robot to each opponent of the conflict in progress. */
  drawConflict(snapshot) {
    const ctx = this.ctx;
    const byId = new Map(snapshot.pedestrians.map((p) => [p.id, p]));
    const [rx, ry] = this.toCanvas(snapshot.robot.x, snapshot.robot.y);
    ctx.save();
    ctx.setLineDash([3, 3]);
    for (const id of snapshot.conflict.opponents) {
      const ped = byId.get(id);
      if (!ped) continue;
      const [px, py] = this.toCanvas(ped.x, ped.y);
      ctx.strokeStyle = id === snapshot.conflict.principal ? COLORS.principal : COLORS.opponent;
      ctx.lineWidth = id === snapshot.conflict.principal ? 2.5 : 1.5;
      ctx.beginPath();
      ctx.moveTo(rx, ry);
      ctx.lineTo(px, py);
      ctx.stroke();
    }
    ctx.restore();
  }

  /** Mission clock, urgency and accumulated costs, top-left of the canvas. */
  drawHud(snapshot) {
    const ctx = this.ctx;
    const mission = snapshot.mission || {};
    const lines = [];
    const clock = formatClock(mission.clock_s ?? snapshot.t);
    const limit = mission.time_limit_s ? ` / ${formatClock(mission.time_limit_s)}` : "";
    lines.push(`mission ${clock}${limit}`);
    if (mission.delay_s !== undefined) lines.push(`delay ${mission.delay_s.toFixed(1)} s`);
    ctx.save();
    ctx.font = "bold 14px system-ui, sans-serif";
    ctx.textBaseline = "top";
    const x = 14;
    let y = 12;
    ctx.fillStyle = "rgba(255, 255, 255, 0.85)";
    ctx.fillRect(x - 6, y - 4, 170, 18 * (lines.length + 1) + 4);
    if (mission.urgent !== undefined) {
      ctx.fillStyle = mission.urgent ? COLORS.urgent : COLORS.hud;
      ctx.fillText(mission.urgent ? "URGENT mission" : "non-urgent mission", x, y);
      y += 18;
    }
    ctx.fillStyle = COLORS.hud;
    for (const line of lines) {
      ctx.fillText(line, x, y);
      y += 18;
    }
    ctx.restore();
  }
}

export function formatClock(seconds) {
  const s = Math.max(0, Math.floor(seconds || 0));
  return `${Math.floor(s / 60)}:${String(s % 60).padStart(2, "0")}`;
}

/**
 * A snapshot between two snapshots: positions and headings of agents present in both
 * are blended by `alpha` in [0, 1]; everything else is taken from `next`.
 */
export function interpolate(prev, next, alpha) {
  if (!prev || alpha >= 1) return next;
  const a = Math.max(0, alpha);
  const before = new Map(prev.pedestrians.map((p) => [p.id, p]));
  const blend = (p, n) => {
    if (!p) return n;
    return {
      ...n,
      x: p.x + (n.x - p.x) * a,
      y: p.y + (n.y - p.y) * a,
      heading: p.heading + angleDiff(n.heading, p.heading) * a,
    };
  };
  return {
    ...next,
    robot: blend(prev.robot, next.robot),
    pedestrians: next.pedestrians.map((n) => blend(before.get(n.id), n)),
  };
}

function angleDiff(a, b) {
  let d = a - b;
  while (d > Math.PI) d -= 2 * Math.PI;
  while (d < -Math.PI) d += 2 * Math.PI;
  return d;
}

/**
 * Rebuilds snapshots from one connection's lean frames (server/frames.py): agents come as
 * integer rows [id, x, y, heading, vx, vy, dwelling] (cm, milliradians, cm/s) when they
 * changed, `gone` lists the ids that left, and the path, conflict, mission and costs come
 * only when they changed. Each agent's zones and cone are derived here from its velocity
 * with the map's `draw.zones` parameters, by the sim's rule (sim/snapshots.py).
 */
export class FrameDecoder {
  /** @param {object} draw the "draw" block of the WebSocket's "map" message */
  constructor(draw) {
    this.draw = draw;
    this.rows = new Map();
    this.parts = {};
  }

  /** The snapshot (docs/contracts.md) after `frame`, a "frame" message. */
  decode(frame) {
    for (const id of frame.gone || []) this.rows.delete(id);
    for (const [id, ...row] of frame.agents || []) this.rows.set(id, row);
    for (const key of ["path", "conflict", "pending", "done", "mission", "costs"]) {
      if (key in frame) this.parts[key] = frame[key];
    }
    const { draw, parts } = this;
    const scale = draw.quantisation.position;
    const t = frame.t / 1000;
    const pedestrians = [];
    for (const id of this.rows.keys()) {
      if (id !== draw.robot.id) pedestrians.push({ ...this.agent(id), radius: draw.pedestrian_radius });
    }
    const { dwelling, ...robot } = this.agent(draw.robot.id);
    return {
      t,
      step: frame.step,
      done: parts.done ?? false,
      robot: {
        ...robot,
        length: draw.robot.length,
        width: draw.robot.width,
        path: (parts.path || []).map(([x, y]) => [x / scale, y / scale]),
      },
      pedestrians,
      conflict: parts.conflict ?? null,
      pending: parts.pending ?? false,
      mission: { ...draw.mission, clock_s: t, ...(parts.mission || {}) },
      costs: parts.costs || {},
    };
  }

  /** The robot's own spaces may be smaller than a person's (draw.robot_zones). */
  zoneParameters(id) {
    const { draw } = this;
    return id === draw.robot.id && draw.robot_zones ? draw.robot_zones : draw.zones;
  }

  agent(id) {
    const [x, y, heading, vx, vy, dwelling] = this.rows.get(id);
    const scale = this.draw.quantisation.position;
    const velocity = [vx / scale, vy / scale];
    return {
      id,
      x: x / scale,
      y: y / scale,
      heading: heading / this.draw.quantisation.angle,
      vx: velocity[0],
      vy: velocity[1],
      dwelling: Boolean(dwelling),
      zones: deriveZones(this.zoneParameters(id), ...velocity),
    };
  }
}

/** An agent's personal and social space and its movement cone, from its velocity. */
export function deriveZones(zones, vx, vy) {
  const speed = Math.hypot(vx, vy);
  const cone = speed > zones.cone_min_speed
    ? { radius: zones.cone_time * speed, half_angle: zones.cone_half_angle }
    : null;
  return { personal: zones.personal, social: zones.social, rear_factor: zones.rear_factor, cone };
}
