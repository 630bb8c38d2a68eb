-- A fragment (not a script by itself), read by end.lua.
-- Finished: kept for the TTL; listed jobs count toward the cap (most in kept, by finish
--   time now), the oldest go first. A client's listing loses the jobs the cap took and
--   the oldest few (prune) whose keys expired, so it does not grow for a client that never
--   lists.
-- Defines listing(job, listings), the key of the job's client's listing, and
--   retire(job, events, kept, ttl, most, now, id, jobs, listings, prune): a finished job's
--   retention (see README.md). ttl in ms; kept is the zset of listed finished jobs; jobs
--   and listings are the prefixes of job keys and listing keys.

local function listing(job, listings)
  local client = redis.call('HGET', job, 'client')
  if client then return listings .. cjson.decode(client) end
end
local function retire(job, events, kept, ttl, most, now, id, jobs, listings, prune)
  local mine = listing(job, listings)
  if mine then
    for _, other in ipairs(redis.call('ZRANGE', mine, 0, tonumber(prune) - 1)) do
      if redis.call('EXISTS', jobs .. other) == 0 then redis.call('ZREM', mine, other) end
    end
  end
  redis.call('PEXPIRE', job, ttl)
  redis.call('PEXPIRE', events, ttl)
  redis.call('ZREMRANGEBYSCORE', kept, '-inf', tonumber(now) - tonumber(ttl) / 1000)
  if redis.call('HGET', job, 'listed') ~= 'true' then return end
  redis.call('ZADD', kept, now, id)
  local over = redis.call('ZCARD', kept) - tonumber(most)
  if over <= 0 then return end
  local old = redis.call('ZPOPMIN', kept, over)
  for i = 1, #old, 2 do
    local theirs = listing(jobs .. old[i], listings)
    if theirs then redis.call('ZREM', theirs, old[i]) end
    redis.call('DEL', jobs .. old[i], jobs .. old[i] .. ':events')
  end
end
