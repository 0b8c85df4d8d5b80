// Sizes the run screen to the viewport: the canvas keeps the map's aspect and grows as far
// as both the viewport's width and height allow, with the dock (run title, prompt, status)
// either beside it or below it, whichever leaves the larger canvas. The page never scrolls
// during a run and the prompt never lies over the map.

const GAP_PX = 12; // .stage's gap (0.75rem)
const BOTTOM_PX = 8; // breathing room under the stage
const MIN_CANVAS_PX = 120;

/**
 * Lays out `stage` (holding `canvas` and `dock`) for a map of `aspect` = width / height.
 * `measureDock()` must give the dock's height with its tallest content (the prompt) shown.
 * Returns {layout, width, height} (CSS pixels) and the buffer's pixelRatio.
 */
export function fitStage(stage, canvas, dock, aspect, measureDock) {
  const top = stage.getBoundingClientRect().top + window.scrollY; // from the page's top
  const availW = stage.parentElement.clientWidth;
  const availH = Math.max(MIN_CANVAS_PX, window.innerHeight - top - BOTTOM_PX);

  stage.dataset.layout = "beside";
  const dockW = dock.getBoundingClientRect().width;
  const besideDockH = measureDock();
  const beside = fitBox(availW - dockW - GAP_PX, availH, aspect);
  const besideFits = besideDockH <= availH;

  stage.dataset.layout = "below";
  const belowDockH = measureDock();
  const below = fitBox(availW, availH - belowDockH - GAP_PX, aspect);

  const useBeside = besideFits && beside.width * beside.height >= below.width * below.height;
  const chosen = useBeside ? beside : below;
  stage.dataset.layout = useBeside ? "beside" : "below";
  const pixelRatio = sizeCanvas(canvas, chosen.width, chosen.height);
  return { layout: stage.dataset.layout, pixelRatio, ...chosen };
}

function fitBox(width, height, aspect) {
  const w = Math.max(MIN_CANVAS_PX, Math.min(width, height * aspect));
  return { width: Math.floor(w), height: Math.floor(w / aspect) };
}

/**
 * The CSS size as given; the drawing buffer at the device's pixel ratio (sharp on phones),
 * which the renderer draws into in CSS pixels (MarketRenderer.pixelRatio).
 */
function sizeCanvas(canvas, width, height) {
  const ratio = Math.min(3, window.devicePixelRatio || 1);
  canvas.style.width = `${width}px`;
  canvas.style.height = `${height}px`;
  const bufferW = Math.round(width * ratio);
  const bufferH = Math.round(height * ratio);
  if (canvas.width !== bufferW) canvas.width = bufferW;
  if (canvas.height !== bufferH) canvas.height = bufferH;
  return ratio;
}

/**
 * The height `dock` takes with `prompt` (and the parts inside it listed in `extras`)
 * shown, measured without painting: they are shown invisibly and restored at once.
 */
export function measureWithShown(dock, prompt, extras) {
  const saved = [prompt, ...extras].map((el) => [el, el.hidden]);
  const visibility = prompt.style.visibility;
  const wasHidden = prompt.hidden;
  if (wasHidden) prompt.style.visibility = "hidden";
  for (const [el] of saved) el.hidden = false;
  const height = dock.getBoundingClientRect().height;
  for (const [el, hidden] of saved) el.hidden = hidden;
  prompt.style.visibility = visibility;
  return height;
}
