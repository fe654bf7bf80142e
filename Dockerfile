# The mock3d web service: `mock3d serve` on port 8000, data in the /data volume.
#
#   docker build -t mock3d .
#   docker run -p 8000:8000 -v mock3d-data:/data mock3d
#
# Past one container (README, "PostgreSQL and several server processes"): the metadata in
# PostgreSQL and the blobs on a volume every container mounts, N server processes each:
#
#   docker run -p 8000:8000 -v /mnt/shared/mock3d:/data \
#       -e MOCK3D_DATABASE_URL=postgresql://mock3d:secret@db.internal:5432/mock3d \
#       mock3d mock3d serve --host 0.0.0.0 --port 8000 --data-dir /data --workers 4
#
# (psycopg's binary wheel brings its own libpq: the image needs nothing more for it.)
#
# Untested here: the machines this project is built on have no Docker engine (README).

# The viewer's npm modules (package-lock.json, runtime packages only): the wheel carries them.
FROM node:20-bookworm-slim AS web
WORKDIR /web
COPY package.json package-lock.json ./
RUN npm ci --omit=dev --no-audit --no-fund

FROM python:3.11-slim-bookworm

# Mesa EGL + llvmpipe for the headless GL renderer (scripts/system-deps.sh, less the test
# tools); without them the service renders with the numpy reference and says so once.
RUN apt-get update \
    && apt-get install -y --no-install-recommends libegl1 libgl1 libgl1-mesa-dri \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
ENV PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1 PYTHONUNBUFFERED=1

# The pinned dependencies first, in their own layer: a source change does not reinstall them.
# (With no web/ folder the build step of tools/wheel_web.py copies nothing.)
COPY pyproject.toml README.md ./
COPY tools ./tools
RUN mkdir server && touch server/__init__.py \
    && pip install . && pip uninstall -y mock3d && rm -rf server build

# The source, installed as a wheel: it carries web/ (the viewer and the GLSL) and the npm
# modules in server/_web, so the tree is not needed afterwards.
COPY server ./server
COPY web ./web
COPY package.json ./
COPY --from=web /web/node_modules ./node_modules
RUN pip install --no-deps . && rm -rf build server web node_modules package.json \
    && useradd --system --uid 10001 mock3d && mkdir /data && chown mock3d /data

USER mock3d
VOLUME /data
EXPOSE 8000
ENV MOCK3D_DATA_DIR=/data
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import urllib.request as u; u.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=4)"]
CMD ["mock3d", "serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/data"]
