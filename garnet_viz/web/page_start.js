// What both pages (page.js and viewer.html) share: what they do first, before the viewer
// bundle loads, and the viewer bundle's rendering (renderViewer); a module each imports,
// served beside them.
//
// Off this machine over plain http a page is no secure context, and crypto.randomUUID,
// which the viewer bundle calls, is missing: the same version-4 UUID from getRandomValues.
if (!crypto.randomUUID) {
  crypto.randomUUID = () => {
    const b = crypto.getRandomValues(new Uint8Array(16));
    b[6] = (b[6] & 0x0f) | 0x40;
    b[8] = (b[8] & 0x3f) | 0x80;
    const h = [...b].map((x) => x.toString(16).padStart(2, "0")).join("");
    return `${h.slice(0, 8)}-${h.slice(8, 12)}-${h.slice(12, 16)}-${h.slice(16, 20)}-${h.slice(20)}`;
  };
}
// The printed link's token (?token=...) has become the session's cookie, which every
// request of the page carries: the address drops it (history, bookmarks, screen shares).
{
  const query = new URLSearchParams(location.search);
  if (query.has("token")) {
    query.delete("token");
    history.replaceState(null, "", `${location.pathname}${query.size ? `?${query}` : ""}${location.hash}`);
  }
}

// The viewer bundle of rerun-notebook renders into a notebook widget, and expects of it an
// anywidget model: these few calls. ``bundle``: the bundle's address; ``url``: the viewer's
// stream; ``panels``: its panels' states (null: its own); ``handlers``: filled with the bundle's handlers of the page's
// messages (``msg:custom``); ``onReady()`` once it is ready; ``onMessage(event, opened)``
// with each message of the viewer as JSON text, and the id of a recording it opened.
// The recordings opened are kept in the page's state, by id (tests wait on it).
export async function renderViewer({bundle, url, panels = null, element, handlers = {}, onReady = () => {}, onMessage = () => {}}) {
  const values = {_url: url, _panel_states: panels, _width: "auto", _height: Math.max(400, window.innerHeight), _fallback_token: null, _theme: null};
  const model = {
    get: (key) => values[key],
    on: (name, callback) => { (handlers[name] ||= []).push(callback); },
    off: () => {},
    send: (message) => {
      if (message === "ready") { document.body.dataset.viewer = "ready"; onReady(); return; }
      const event = typeof message === "string" ? message : JSON.stringify(message);
      const opened = event.includes('"recording_open"') ? JSON.parse(event).recording_id : null;
      if (opened) document.body.dataset.opened = `${document.body.dataset.opened || ""} ${opened}`.trim();
      onMessage(event, opened);
    },
  };
  const widget = (await import(bundle)).default;
  widget.render({model, el: element});
}
