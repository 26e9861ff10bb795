# Winnow: the server (`winnow serve`) or the worker (`winnow worker`), headless MuJoCo on osmesa.
# Build from the repository root: docker build -f docker/Dockerfile -t winnow .
FROM python:3.11-slim-bookworm

# Headless OpenGL for MuJoCo's renderer (osmesa on a CPU; egl where there is a GPU).
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends libosmesa6 libgl1 libegl1 \
    && rm -rf /var/lib/apt/lists/*

ENV MUJOCO_GL=osmesa \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    WINNOW_DATA_DIR=/data

WORKDIR /app
# torch first, as the Makefile does, so that its build is the one the project pins.
RUN pip install torch==2.13.0
COPY pyproject.toml README.md ./
COPY trainer ./trainer
COPY server ./server
COPY frontend ./frontend
# Editable, so that the server finds frontend/ beside its package (server/pages.py).
RUN pip install -e .

RUN groupadd --gid 10001 winnow \
    && useradd --create-home --uid 10001 --gid 10001 winnow \
    && mkdir -p /data \
    && chown winnow:winnow /data
USER 10001:10001
VOLUME ["/data"]
EXPOSE 8000

HEALTHCHECK --interval=30s --timeout=5s \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health')"]

CMD ["winnow", "serve", "--host", "0.0.0.0", "--data-dir", "/data"]
