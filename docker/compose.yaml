# The server and the worker in two containers sharing the data folder (SQLite store and
# artifacts) on one volume. Start with: docker compose -f docker/compose.yaml up --build
# The sign-in link is printed once, in: docker compose -f docker/compose.yaml logs server
services:
  server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: winnow:latest
    command: ["winnow", "serve", "--host", "0.0.0.0", "--data-dir", "/data", "--no-worker"]
    environment:
      WINNOW_TASK: reacher-two-targets
      WINNOW_BUDGET: default
    ports:
      - "127.0.0.1:8000:8000"  # loopback only on the host, as `winnow serve` does
    volumes:
      - winnow-data:/data
    restart: unless-stopped

  worker:
    image: winnow:latest
    depends_on:
      server:
        condition: service_healthy
    command: ["winnow", "worker", "--data-dir", "/data"]
    volumes:
      - winnow-data:/data
    healthcheck:
      disable: true
    restart: unless-stopped

volumes:
  winnow-data:
