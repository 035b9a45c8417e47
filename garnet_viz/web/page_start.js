// What both pages (page.js and viewer.html) do first, before the viewer bundle loads; a
// module each imports, served beside them.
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
