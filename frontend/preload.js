// The next batch, warmed before it is shown: as soon as an episode's candidates exist, their
// clips are fetched (a few at a time) into memory, so that every clip of the new
// grid plays at once instead of buffering one by one. A failed fetch falls back to the URL.

const CONCURRENCY = 6; // a browser's connections per host over HTTP/1.1
const MAX_BYTES = 64 * 2 ** 20; // per batch; past this, the rest stream from the server as usual

export class Preloader {
  constructor() {
    // episode id -> { promise, urls: Map(candidate id -> { clip, poster }) }
    this.episodes = new Map();
  }

  // Fetch the clips and posters of these candidates (once per episode); onProgress(done, total).
  warm(episodeId, candidates, onProgress = () => {}) {
    const known = this.episodes.get(episodeId);
    if (known) return known.promise;
    const urls = new Map();
    const jobs = [];
    for (const c of candidates) {
      const slot = {};
      urls.set(c.id, slot);
      // With its clip in memory a card shows the clip's first frame: no poster needed.
      if (c.clip_url) jobs.push([slot, "clip", c.clip_url]);
      else if (c.poster_url) jobs.push([slot, "poster", c.poster_url]);
    }
    let done = 0;
    let bytes = 0;
    onProgress(done, jobs.length);
    const next = async () => {
      for (let job = jobs.shift(); job; job = jobs.shift()) {
        const [slot, kind, url] = job;
        if (bytes < MAX_BYTES) {
          try {
            const response = await fetch(url, { credentials: "same-origin" });
            if (response.ok) {
              const blob = await response.blob();
              bytes += blob.size;
              slot[kind] = URL.createObjectURL(blob);
            }
          } catch {
            // the element fetches it itself when shown
          }
        }
        onProgress(++done, done + jobs.length);
      }
    };
    const promise = Promise.all(Array.from({ length: CONCURRENCY }, next)).then(() => urls);
    this.episodes.set(episodeId, { promise, urls });
    return promise;
  }

  // The in-memory URLs of a candidate's clip and poster, where they were fetched.
  urls(episodeId, candidateId) {
    return this.episodes.get(episodeId)?.urls.get(candidateId) ?? {};
  }

  // Free every episode's clips but the one shown.
  keepOnly(episodeId) {
    for (const [id, entry] of this.episodes) {
      if (id === episodeId) continue;
      entry.promise.then((urls) => {
        for (const slot of urls.values()) {
          for (const url of Object.values(slot)) URL.revokeObjectURL(url);
        }
      });
      this.episodes.delete(id);
    }
  }
}
